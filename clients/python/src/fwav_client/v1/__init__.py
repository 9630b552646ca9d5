"""Generated fwav.v1 messages and stubs (grpcio-tools). Do not edit:
regenerate with clients/generate.sh."""
