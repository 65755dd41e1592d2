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
    # HAProxy (at its fixed address below) names each client in a PROXY v2 header: the per-address limits
    # count each student, not the proxy (docs/proxy.md)
    command: ["vpp-app", "--host", "0.0.0.0", "--port", "8080", "--trusted-proxy", "10.89.0.2"]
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
    networks:
      default:
        ipv4_address: 10.89.0.2
    depends_on:
      - vpp
    restart: unless-stopped
networks:
  default:
    ipam:
      config:
        - subnet: 10.89.0.0/24
          ip_range: 10.89.0.128/25  # the replicas' addresses, never HAProxy's
