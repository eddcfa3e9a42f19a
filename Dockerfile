# Multi-stage build: compile claydem, then ship the binary alone in a slim image.
#
#   docker build -t claydem .
#   docker run -p 8080:8080 -e CLAYDEM_TOKEN=... -v claydem-data:/data claydem
#
# The cache mounts below need BuildKit (the default builder from Docker 23; DOCKER_BUILDKIT=1 on
# 20.10). There is no `# syntax=` line on purpose: BuildKit's built-in Dockerfile frontend reads
# this file, so the build fetches no frontend image and works behind a registry mirror or offline
# with the two base images already loaded.
FROM rust:1-bookworm AS build
WORKDIR /src
COPY . .
# No debug info in the image's binary (the release profile keeps some for profiling). The
# registry and target caches survive between builds (BuildKit); the binary is copied out.
ENV CARGO_PROFILE_RELEASE_DEBUG=0
RUN --mount=type=cache,target=/usr/local/cargo/registry \
    --mount=type=cache,target=/src/target \
    cargo build --release --locked --bin claydem && cp target/release/claydem /claydem

FROM debian:bookworm-slim
RUN useradd --system --uid 10001 --user-group --home-dir /data --shell /usr/sbin/nologin claydem \
    && mkdir -p /data && chown claydem:claydem /data
COPY --from=build /claydem /usr/local/bin/claydem
USER claydem
WORKDIR /data
# The database lives on the volume: jobs and results survive a new container.
ENV CLAYDEM_DB=/data/claydem.db
VOLUME ["/data"]
EXPOSE 8080
# Binding 0.0.0.0 requires a token: `claydem serve` reads CLAYDEM_TOKEN from the environment and
# refuses to start without one. SIGTERM (docker stop) shuts down gracefully, returning running
# jobs to the queue; it waits up to 10 s for the solvers, so give `docker stop` a little more.
STOPSIGNAL SIGTERM
ENTRYPOINT ["claydem"]
CMD ["serve", "--addr", "0.0.0.0:8080"]
