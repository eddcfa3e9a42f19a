# Multi-stage build: compile claydem, then ship the binary alone in a slim image.
FROM rust:1-bookworm AS build
WORKDIR /src
COPY . .
RUN cargo build --release --bin claydem

FROM debian:bookworm-slim
RUN useradd --system --uid 10001 --home-dir /data claydem && mkdir -p /data && chown claydem /data
COPY --from=build /src/target/release/claydem /usr/local/bin/claydem
USER claydem
VOLUME ["/data"]
EXPOSE 8080
# Binding 0.0.0.0 requires a token: pass CLAYDEM_TOKEN in the environment.
ENV CLAYDEM_DB=/data/claydem.db
CMD ["claydem", "serve", "--addr", "0.0.0.0:8080"]
