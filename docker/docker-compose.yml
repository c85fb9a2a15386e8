# The capstack demo without installing anything:   cd docker && docker compose up --build
# then open http://127.0.0.1:8080/ (README: "Docker demo").
#   server  capstack-server with the dashboard; published on 127.0.0.1 only.
#   demo    a teleop client replaying the recorded demo motion (retargeted skeleton) and a
#           rendered AprilTag image sequence (a moving obstacle) through the public API, in a loop.
# The operator token comes from the environment (CAPSTACK_TOKEN, e.g. in docker/.env); the demo
# client holds the operator role with it — give it back in the dashboard by stopping the demo
# (docker compose stop demo), then take the role in the browser with the same token.
# CAPSTACK_ROBOT=mujoco runs the robot as a MuJoCo physics simulation (the loop closes on its
# measured joints; the dashboard shows the commanded robot as a ghost); kinematic is the default.
services:
  server:
    build:
      context: ..
      dockerfile: docker/Dockerfile
      target: runtime
    image: capstack:latest
    environment:
      CAPSTACK_TOKEN: ${CAPSTACK_TOKEN:?set CAPSTACK_TOKEN (e.g. in docker/.env) to the operator token}
      CAPSTACK_ROBOT: ${CAPSTACK_ROBOT:-kinematic}
    ports:
      - "127.0.0.1:${CAPSTACK_HOST_PORT:-8080}:8080"
    restart: unless-stopped

  demo:
    build:
      context: ..
      dockerfile: docker/Dockerfile
      target: demo
    image: capstack-demo:latest
    environment:
      CAPSTACK_URL: ws://server:8080/ws
      CAPSTACK_TOKEN: ${CAPSTACK_TOKEN:?set CAPSTACK_TOKEN (e.g. in docker/.env) to the operator token}
    depends_on:
      server:
        condition: service_healthy
    restart: on-failure
