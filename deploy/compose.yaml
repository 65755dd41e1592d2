# N vpp-app instances behind HAProxy on one port:
#     VPP_TOKEN=some-secret docker compose -f deploy/compose.yaml up --build --scale vpp=3
# then open http://THIS-MACHINE:8080/?token=some-secret (without VPP_TOKEN: http://THIS-MACHINE:8080/).
# HAProxy finds the replicas of "vpp" through Docker's DNS (up to 8: deploy/haproxy.cfg) and sends each new
# tab to the one with the fewest open tabs; an instance that fails its health check gets no new tabs, and
# Docker restarts it.
services:
  vpp:
    build:
      context: ..
      dockerfile: Dockerfile
    image: vpp-app
    # behind HAProxy every tab comes from HAProxy's address: a per-address limit would count the whole class as one client
    command: ["vpp-app", "--host", "0.0.0.0", "--port", "8080", "--tabs-per-client", "0"]
    environment:
      VPP_TOKEN: ${VPP_TOKEN:-}
    deploy:
      replicas: 2
    restart: unless-stopped
    expose:
      - "8080"
  haproxy:
    build:
      context: .
      dockerfile: haproxy.Dockerfile
    ports:
      - "8080:8080"
    depends_on:
      - vpp
    restart: unless-stopped
