# The live demonstrator: vpp-app on port 8080 (http://localhost:8080 once mapped, e.g. docker run -p 8080:8080 IMAGE).
FROM python:3.11-slim
WORKDIR /src
COPY . .
RUN pip install --no-cache-dir .
EXPOSE 8080
CMD ["vpp-app", "--host", "0.0.0.0", "--port", "8080"]
