# capstack: the teleoperation server with its dashboard, and the demo teleop client.
# Build from the repository root (docker-compose.yml does):
#   docker build -f docker/Dockerfile -t capstack .                  # the server (target runtime)
#   docker build -f docker/Dockerfile --target demo -t capstack-demo .
# Stages: build (Debian 12 + the [build] packages of scripts/debian-packages.txt, installed and
# compiled by scripts/setup.sh exactly as on a workstation; the dashboard by web/prepare.sh;
# docker/stage.sh assembles the shipped tree and lists the runtime libraries' packages) →
# runtime (debian:bookworm-slim + those packages + the [runtime] tools; non-root) → demo
# (runtime + the [demo] packages for clients/replay.py).

FROM debian:bookworm AS build
ENV DEBIAN_FRONTEND=noninteractive
WORKDIR /src
# The package list and the scripts that read it first: this layer is rebuilt only when they change.
COPY scripts/setup.sh scripts/packages.sh scripts/debian-packages.txt scripts/
RUN scripts/setup.sh --only build --no-build && rm -rf /var/lib/apt/lists/*
COPY . .
RUN scripts/setup.sh --only build docker \
 && web/prepare.sh \
 && docker/stage.sh build/docker /opt/capstack

FROM debian:bookworm-slim AS runtime
ENV DEBIAN_FRONTEND=noninteractive
COPY --from=build /opt/capstack /opt/capstack
COPY scripts/packages.sh scripts/debian-packages.txt /tmp/capstack-packages/
RUN apt-get update -qq \
 && apt-get install -y -qq --no-install-recommends \
      $(cat /opt/capstack/runtime-packages.txt) $(/tmp/capstack-packages/packages.sh runtime) \
 && rm -rf /var/lib/apt/lists/* /tmp/capstack-packages \
 && useradd --system --uid 10001 --user-group --home-dir /opt/capstack --shell /usr/sbin/nologin capstack
USER capstack
WORKDIR /opt/capstack
ENV CAPSTACK_BIND=0.0.0.0 CAPSTACK_PORT=8080
EXPOSE 8080
HEALTHCHECK --interval=10s --timeout=3s --start-period=10s --retries=3 \
  CMD curl -fsS "http://127.0.0.1:${CAPSTACK_PORT}/healthz" >/dev/null || exit 1
ENTRYPOINT ["/opt/capstack/entrypoint.sh"]

FROM runtime AS demo
USER root
COPY scripts/packages.sh scripts/debian-packages.txt /tmp/capstack-packages/
RUN apt-get update -qq \
 && apt-get install -y -qq --no-install-recommends $(/tmp/capstack-packages/packages.sh demo) \
 && rm -rf /var/lib/apt/lists/* /tmp/capstack-packages
USER capstack
HEALTHCHECK NONE
ENTRYPOINT ["/opt/capstack/demo-client.sh"]
