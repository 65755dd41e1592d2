# The live demonstrator: vpp-app on port 8080 (docker run -p 8080:8080 IMAGE). On a shared network give it a
# token (docker run -e VPP_TOKEN=some-secret ...) and open the address it prints. Several replicas behind a
# load balancer: deploy/ (HAProxy and a compose file).
FROM python:3.11-slim
ENV PYTHONDONTWRITEBYTECODE=1 PYTHONUNBUFFERED=1 PIP_NO_CACHE_DIR=1 PIP_DISABLE_PIP_VERSION_CHECK=1
WORKDIR /src
COPY pyproject.toml setup.py MANIFEST.in README.md CHANGELOG.md CONTRIBUTING.md ./
COPY vpp ./vpp
COPY viewer ./viewer
COPY app ./app
COPY lessons ./lessons
# docs/ is read by the lessons and the static site: setup.py copies it, the README, the CHANGELOG and CONTRIBUTING
# into the package (lessons/repo/) when pip builds the wheel (python -m lessons --site OUT works in the image, from any folder)
COPY docs ./docs
# pip install brings the robots' meshes (example-robot-data) and their readers (pycollada for the UR5's COLLADA
# files); the second line fails the build if a mesh of a robot the app offers cannot be read
RUN pip install . \
 && python -c "import collada, os, trimesh; from vpp.robot import load, robot_names; \
m = [g.meshPath for r in robot_names() for g in load(r).visual_model.geometryObjects if os.path.isfile(g.meshPath)]; \
assert m and all(len(trimesh.load(p, force='mesh').faces) for p in m); print(len(m), 'robot meshes read')" \
 && cd / && python -c "from lessons._text import source; \
assert all(source(p) for p in ('docs/model.md', 'docs/REPRODUCTION.md', 'README.md', 'lessons/GLOSSARY.md', 'lessons/figures/l02_transformations.png')); \
print('lesson data installed')"
RUN useradd --create-home --uid 10001 --shell /usr/sbin/nologin vpp
USER vpp
WORKDIR /home/vpp
EXPOSE 8080
HEALTHCHECK --interval=30s --timeout=5s --start-period=60s --retries=3 \
  CMD ["python", "-c", "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8080/healthz', timeout=4)"]
CMD ["vpp-app", "--host", "0.0.0.0", "--port", "8080"]
