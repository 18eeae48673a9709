# The eventpro binary and the paper's graph files, for the Kubernetes Jobs beside this file.
# Build from the repository root:
#   docker build -f deploy/k8s/Dockerfile --build-arg GIT_REVISION=$(git describe --always --dirty --abbrev=12) -t eventpro:latest .
# Stage 1 builds in the Rust image (the toolchain the project pins); stage 2 is a small
# Debian with only what a run needs: the binary, a TrueType font for the figures, the graphs.
FROM rust:1.95-slim-bookworm AS build
# C builds of dependencies (zstd, lz4, aws-lc through Rerun's gRPC client) need a compiler,
# which the slim image has, and may look for cmake and pkg-config.
RUN apt-get update \
    && apt-get install -y --no-install-recommends cmake pkg-config \
    && rm -rf /var/lib/apt/lists/*
WORKDIR /src
COPY . .
# No .git in the build context: the revision comes in as an argument, for run provenance.
ARG GIT_REVISION=unknown
ENV EVENTPRO_GIT_REVISION=${GIT_REVISION}
RUN cargo build --release --locked --bin eventpro

FROM debian:bookworm-slim
RUN apt-get update \
    && apt-get install -y --no-install-recommends fonts-dejavu-core \
    && rm -rf /var/lib/apt/lists/*
COPY --from=build /src/target/release/eventpro /usr/local/bin/eventpro
COPY deploy/run-shard.sh /usr/local/bin/eventpro-shard
COPY experiments /opt/eventpro/experiments
WORKDIR /opt/eventpro
ENTRYPOINT ["eventpro"]
