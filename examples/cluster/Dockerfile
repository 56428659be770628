# The hilbench image of examples/cluster/*.yaml, built from the repository:
#   docker build -f examples/cluster/Dockerfile -t hilbench:latest .
FROM rust:1-bookworm AS build
WORKDIR /src
COPY . .
RUN cargo build --release -p hilbench --bin hilbench

FROM debian:bookworm-slim
COPY --from=build /src/target/release/hilbench /usr/local/bin/hilbench
ENTRYPOINT []
CMD ["hilbench", "--help"]
