//! Readers for the deployment files, shared by `tests/it/deploy_files.rs` and
//! `tests/it/deploy_integration.rs`: a small Dockerfile parser, YAML loading,
//! the environment variable names and subcommands the built `fwav` binary
//! documents in its `--help`, and a few parsers (ports, durations).

use crate::util;
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::process::Command;

use serde_yaml_ng::Value;

/// The repository root.
pub fn root() -> PathBuf {
    util::root()
}

/// Reads a repository file, naming it on failure.
pub fn read(rel: &str) -> String {
    let p = root().join(rel);
    std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

/// One Dockerfile instruction with its continuation lines joined.
#[derive(Debug, Clone)]
pub struct Instruction {
    /// 1-based line where it starts.
    pub line: usize,
    /// Upper-case keyword (`FROM`, `RUN`, ...).
    pub keyword: String,
    /// Everything after the keyword, continuations joined with a space.
    pub args: String,
}

impl Instruction {
    /// The arguments as a JSON array (exec form), if they are one.
    pub fn exec_form(&self) -> Option<Vec<String>> {
        json_array(&self.args)
    }

    /// Splits leading `--flag=value` options from the rest.
    pub fn flags(&self) -> (BTreeMap<String, String>, String) {
        let mut flags = BTreeMap::new();
        let mut rest = self.args.trim();
        while let Some(stripped) = rest.strip_prefix("--") {
            let end = stripped.find(char::is_whitespace).unwrap_or(stripped.len());
            let (flag, tail) = stripped.split_at(end);
            let (k, v) = flag.split_once('=').unwrap_or((flag, ""));
            flags.insert(k.to_owned(), v.to_owned());
            rest = tail.trim_start();
        }
        (flags, rest.to_owned())
    }
}

/// Parses a JSON array of strings.
pub fn json_array(text: &str) -> Option<Vec<String>> {
    let t = text.trim();
    if !t.starts_with('[') {
        return None;
    }
    serde_json::from_str(t).ok()
}

/// One build stage.
#[derive(Debug, Clone)]
pub struct Stage {
    /// Base image with global ARG defaults substituted.
    pub image: String,
    /// `AS` name, if any.
    pub name: Option<String>,
    /// The stage's instructions after its FROM.
    pub instructions: Vec<Instruction>,
}

impl Stage {
    /// The instructions with this keyword.
    pub fn all(&self, keyword: &str) -> Vec<&Instruction> {
        self.instructions
            .iter()
            .filter(|i| i.keyword == keyword)
            .collect()
    }

    /// The single instruction with this keyword (panics on none or several).
    pub fn one(&self, keyword: &str) -> &Instruction {
        let all = self.all(keyword);
        assert_eq!(
            all.len(),
            1,
            "stage {:?}: expected exactly one {keyword}, found {}",
            self.name,
            all.len()
        );
        all[0]
    }

    /// Environment set by ENV instructions in this stage (`K=V` pairs).
    pub fn env(&self) -> BTreeMap<String, String> {
        let mut env = BTreeMap::new();
        for i in self.all("ENV") {
            for (k, v) in key_values(&i.args) {
                env.insert(k, v);
            }
        }
        env
    }
}

/// A parsed Dockerfile.
#[derive(Debug, Clone)]
pub struct Dockerfile {
    /// `ARG` defaults declared before the first FROM.
    pub global_args: BTreeMap<String, String>,
    /// The stages in order.
    pub stages: Vec<Stage>,
}

impl Dockerfile {
    /// Reads and parses the repository's Dockerfile.
    pub fn load() -> Self {
        Self::parse(&read("Dockerfile"))
    }

    /// Parses Dockerfile text: comments, `\` continuations (comment lines
    /// inside a continuation are dropped, as Docker does), stages.
    pub fn parse(text: &str) -> Self {
        let mut instructions = Vec::new();
        let mut current: Option<(usize, String)> = None;
        for (n, raw) in text.lines().enumerate() {
            let trimmed = raw.trim();
            if trimmed.starts_with('#') || (trimmed.is_empty() && current.is_none()) {
                continue;
            }
            let (body, continues) = match trimmed.strip_suffix('\\') {
                Some(b) => (b.trim_end(), true),
                None => (trimmed, false),
            };
            match &mut current {
                Some((_, acc)) => {
                    acc.push(' ');
                    acc.push_str(body.trim());
                }
                None => current = Some((n + 1, body.to_owned())),
            }
            if !continues {
                let (line, full) = current.take().expect("an instruction in progress");
                let full = full.trim().to_owned();
                let (kw, args) = full.split_once(char::is_whitespace).unwrap_or((&full, ""));
                instructions.push(Instruction {
                    line,
                    keyword: kw.to_ascii_uppercase(),
                    args: args.trim().to_owned(),
                });
            }
        }
        assert!(current.is_none(), "Dockerfile ends inside a continuation");

        let mut global_args = BTreeMap::new();
        let mut stages: Vec<Stage> = Vec::new();
        for i in instructions {
            if i.keyword == "FROM" {
                let words: Vec<&str> = i.args.split_whitespace().collect();
                let words: Vec<&str> = words.into_iter().filter(|w| !w.starts_with("--")).collect();
                let image = substitute(words[0], &global_args);
                let name = match words.as_slice() {
                    [_, as_kw, name] if as_kw.eq_ignore_ascii_case("as") => {
                        Some((*name).to_owned())
                    }
                    [_] => None,
                    other => panic!("line {}: unexpected FROM form {other:?}", i.line),
                };
                stages.push(Stage {
                    image,
                    name,
                    instructions: Vec::new(),
                });
            } else if let Some(stage) = stages.last_mut() {
                stage.instructions.push(i);
            } else {
                assert_eq!(
                    i.keyword, "ARG",
                    "line {}: only ARG may precede the first FROM",
                    i.line
                );
                let (k, v) = i.args.split_once('=').unwrap_or((&i.args, ""));
                global_args.insert(k.trim().to_owned(), v.trim().trim_matches('"').to_owned());
            }
        }
        Self {
            global_args,
            stages,
        }
    }

    /// The stage with this `AS` name.
    pub fn stage(&self, name: &str) -> &Stage {
        self.stages
            .iter()
            .find(|s| s.name.as_deref() == Some(name))
            .unwrap_or_else(|| panic!("no stage named {name}"))
    }

    /// The last stage (what `docker build` produces by default).
    pub fn final_stage(&self) -> &Stage {
        self.stages.last().expect("at least one stage")
    }
}

/// Replaces `${NAME}` and `$NAME` with values from `vars`.
pub fn substitute(text: &str, vars: &BTreeMap<String, String>) -> String {
    let mut out = text.to_owned();
    for (k, v) in vars {
        out = out.replace(&format!("${{{k}}}"), v);
        out = out.replace(&format!("${k}"), v);
    }
    out
}

/// Splits `K=V K2="V 2"` (ENV, LABEL) into pairs.
pub fn key_values(text: &str) -> Vec<(String, String)> {
    let mut out = Vec::new();
    let mut chars = text.chars().peekable();
    loop {
        while chars.peek().is_some_and(|c| c.is_whitespace()) {
            chars.next();
        }
        if chars.peek().is_none() {
            break;
        }
        let key: String = chars.by_ref().take_while(|c| *c != '=').collect();
        let mut value = String::new();
        if chars.peek() == Some(&'"') {
            chars.next();
            for c in chars.by_ref() {
                if c == '"' {
                    break;
                }
                value.push(c);
            }
        } else {
            while let Some(c) = chars.peek() {
                if c.is_whitespace() {
                    break;
                }
                value.push(*c);
                chars.next();
            }
        }
        out.push((key.trim().to_owned(), value));
    }
    out
}

/// Output of the built `fwav` binary with these arguments (must succeed).
pub fn fwav_output(args: &[&str]) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_fwav"))
        .args(args)
        .env_remove("FWAV_LOG")
        .output()
        .expect("run fwav");
    assert!(
        out.status.success(),
        "fwav {args:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8(out.stdout).expect("utf-8 help")
}

/// The `[env: NAME=...]` names a `--help` text documents.
pub fn env_names_in_help(help: &str) -> BTreeSet<String> {
    let mut names = BTreeSet::new();
    for (i, _) in help.match_indices("[env: ") {
        let tail = &help[i + 6..];
        let end = tail.find(['=', ']']).expect("env annotation closes");
        names.insert(tail[..end].to_owned());
    }
    names
}

/// Settings of issue 14 that the deployment files use and that the TLS /
/// token and admin-listener work adds to `fwav serve` and `fwav health`
/// (`--insecure`, `--tls-cert`, `--tls-key`, `--tls-client-ca`, `--tokens`,
/// `--admin-listen`, client `--ca-cert`). Accepted by [`documented_env`]
/// until the binary documents them; once it does, this list is redundant.
pub const AGREED_ENV: &[&str] = &[
    "FWAV_INSECURE",
    "FWAV_TLS_CERT",
    "FWAV_TLS_KEY",
    "FWAV_TLS_CLIENT_CA",
    "FWAV_TOKENS_FILE",
    "FWAV_ADMIN_LISTEN",
    "FWAV_CA_CERT",
];

/// Every environment variable `fwav serve` and `fwav health` read (plus
/// [`AGREED_ENV`]).
pub fn documented_env() -> BTreeSet<String> {
    let mut names = env_names_in_help(&fwav_output(&["serve", "--help"]));
    names.extend(env_names_in_help(&fwav_output(&["health", "--help"])));
    names.extend(AGREED_ENV.iter().map(|n| (*n).to_owned()));
    assert!(
        names.contains("FWAV_LISTEN") && names.contains("FWAV_SHUTDOWN_GRACE_S"),
        "help parsing found {names:?}"
    );
    names
}

/// The subcommand names listed in `fwav --help`.
pub fn subcommands() -> BTreeSet<String> {
    let help = fwav_output(&["--help"]);
    let mut in_commands = false;
    let mut names = BTreeSet::new();
    for line in help.lines() {
        if line.trim_end() == "Commands:" {
            in_commands = true;
            continue;
        }
        if in_commands {
            if !line.starts_with("  ") {
                break;
            }
            if let Some(word) = line.split_whitespace().next() {
                names.insert(word.to_owned());
            }
        }
    }
    names
}

/// The `--long` options a `--help` text documents.
pub fn long_options(help: &str) -> BTreeSet<String> {
    help.split(|c: char| c.is_whitespace() || c == ',' || c == '=' || c == '[' || c == ']')
        .filter(|w| w.starts_with("--") && w.len() > 2)
        .map(|w| w.trim_end_matches(|c: char| !c.is_ascii_alphanumeric()))
        .map(str::to_owned)
        .collect()
}

/// All YAML documents of a file (empty documents dropped).
pub fn yaml_docs(path: &Path) -> Vec<Value> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    yaml_docs_str(&text, &path.display().to_string())
}

/// All YAML documents of a string (empty documents dropped).
pub fn yaml_docs_str(text: &str, what: &str) -> Vec<Value> {
    use serde::Deserialize;
    serde_yaml_ng::Deserializer::from_str(text)
        .map(|d| Value::deserialize(d).unwrap_or_else(|e| panic!("{what}: {e}")))
        .filter(|v| !v.is_null())
        .collect()
}

/// A string field (panics naming the path when absent or not a string).
pub fn s<'a>(v: &'a Value, path: &str) -> &'a str {
    at(v, path)
        .as_str()
        .unwrap_or_else(|| panic!("{path}: not a string in {v:?}"))
}

/// The value at a dotted path (`Null` when absent). Numeric parts index
/// sequences.
pub fn at<'a>(v: &'a Value, path: &str) -> &'a Value {
    let mut cur = v;
    for part in path.split('.') {
        cur = match part.parse::<usize>() {
            Ok(i) if cur.is_sequence() => &cur[i],
            _ => &cur[part],
        };
    }
    cur
}

/// An integer field (also accepts a numeric string).
pub fn int(v: &Value, path: &str) -> i64 {
    let x = at(v, path);
    x.as_i64()
        .or_else(|| x.as_str().and_then(|s| s.parse().ok()))
        .unwrap_or_else(|| panic!("{path}: not an integer: {x:?}"))
}

/// The port of `host:port` or `scheme://host:port`.
pub fn port_of(addr: &str) -> u16 {
    let tail = addr.rsplit(':').next().expect("has a colon");
    tail.trim_end_matches('/')
        .parse()
        .unwrap_or_else(|e| panic!("no port in {addr:?}: {e}"))
}

/// Seconds in a compose duration (`15s`, `1m30s`, `500ms`, `2h`).
pub fn duration_s(text: &str) -> f64 {
    let mut total = 0.0;
    let mut num = String::new();
    let mut chars = text.trim().chars().peekable();
    while let Some(c) = chars.next() {
        if c.is_ascii_digit() || c == '.' {
            num.push(c);
            continue;
        }
        let mut unit = c.to_string();
        while chars.peek().is_some_and(|c| c.is_ascii_alphabetic()) {
            unit.push(chars.next().unwrap());
        }
        let n: f64 = num
            .parse()
            .unwrap_or_else(|_| panic!("bad duration {text:?}"));
        num.clear();
        total += n * match unit.as_str() {
            "h" => 3600.0,
            "m" => 60.0,
            "s" => 1.0,
            "ms" => 1e-3,
            "us" => 1e-6,
            other => panic!("unit {other:?} in {text:?}"),
        };
    }
    assert!(num.is_empty(), "duration {text:?} lacks a unit");
    total
}

/// The compose file's single service.
pub fn compose_service() -> Value {
    let docs = yaml_docs(&root().join("deploy/compose.yaml"));
    assert_eq!(docs.len(), 1, "compose.yaml is one document");
    let services = docs[0]["services"]
        .as_mapping()
        .expect("compose services mapping");
    assert_eq!(services.len(), 1, "compose runs exactly one service");
    services.values().next().unwrap().clone()
}

/// The compose service's environment as a map.
pub fn compose_env(service: &Value) -> BTreeMap<String, String> {
    let env = &service["environment"];
    let mut out = BTreeMap::new();
    if let Some(m) = env.as_mapping() {
        for (k, v) in m {
            let v = match v {
                Value::String(s) => s.clone(),
                Value::Number(n) => n.to_string(),
                Value::Bool(b) => b.to_string(),
                other => panic!("compose env value {other:?}"),
            };
            out.insert(k.as_str().expect("env key").to_owned(), v);
        }
    } else if let Some(seq) = env.as_sequence() {
        for item in seq {
            let (k, v) = item
                .as_str()
                .and_then(|s| s.split_once('='))
                .expect("KEY=VALUE");
            out.insert(k.to_owned(), v.to_owned());
        }
    }
    out
}

/// The vehicle TOML of the chart's all-features values file.
pub fn chart_vehicle_toml() -> String {
    let values = yaml_docs(&root().join("deploy/helm/fwav/ci/all-features-values.yaml"));
    s(&values[0], "vehicle.toml").to_owned()
}
