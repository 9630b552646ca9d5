//! `InfoService`: the GetServerInfo handler ([`InfoApi`]). The answer is
//! built by [`super::convert::info`].

use std::sync::Arc;

use tonic::{Request, Response, Status};

use super::{ServiceContext, convert, pb};

/// The InfoService implementation.
#[derive(Debug, Clone)]
pub struct InfoApi {
    ctx: Arc<ServiceContext>,
}

impl InfoApi {
    /// A service over the shared context.
    pub fn new(ctx: Arc<ServiceContext>) -> Self {
        Self { ctx }
    }

    /// The answer GetServerInfo gives (also used by the CLI).
    pub fn info(&self) -> pb::GetServerInfoResponse {
        convert::info::server_info_to_pb(&self.ctx, build_description())
    }
}

/// `"<git commit or unknown> <profile>"`, fixed at build time.
pub fn build_description() -> String {
    let commit = option_env!("FWAV_GIT_COMMIT").unwrap_or("unknown-commit");
    let profile = if cfg!(debug_assertions) {
        "debug"
    } else {
        "release"
    };
    format!("{commit} {profile}")
}

#[tonic::async_trait]
impl pb::info_service_server::InfoService for InfoApi {
    async fn get_server_info(
        &self,
        _request: Request<pb::GetServerInfoRequest>,
    ) -> Result<Response<pb::GetServerInfoResponse>, Status> {
        Ok(Response::new(self.info()))
    }
}
