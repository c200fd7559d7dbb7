# The whole product: `docker compose up --build`, then open http://localhost:8000/
#
#   frontend  builds the dashboard (Vite) into the shared volume `dashboard`, then exits
#   backend   the FastAPI service on port 8000: the API, the built dashboard, and the 3D viewer
#             (one viser server per open session inside the container, reached through the
#             service's websocket proxy on the same port)
#
# Configuration through the environment (see README): HANDBENCH_ACCESS_TOKEN (required: the service
# listens on the network inside the container, and refuses to start without a token of ≥ 16
# characters — e.g. `HANDBENCH_ACCESS_TOKEN=$(openssl rand -hex 24) docker compose up --build`, then
# open http://localhost:8000/?token=…), HANDBENCH_ALLOWED_HOSTS (names besides localhost the service
# is reached by), HANDBENCH_CORS_ORIGIN, HANDBENCH_MAX_UPLOAD_MB, HANDBENCH_PORT (the host port).
services:
  frontend:
    build:
      context: .
      dockerfile: frontend/Dockerfile
    volumes:
      - dashboard:/dashboard

  backend:
    build:
      context: .
      dockerfile: backend/Dockerfile
    depends_on:
      frontend:
        condition: service_completed_successfully
    ports:
      - "${HANDBENCH_PORT:-8000}:8000"
    environment:
      HANDBENCH_HOST: 0.0.0.0
      HANDBENCH_PORT: "8000"
      HANDBENCH_DATA_DIR: /data
      HANDBENCH_FRONTEND_DIR: /dashboard
      HANDBENCH_ACCESS_TOKEN: ${HANDBENCH_ACCESS_TOKEN:?set HANDBENCH_ACCESS_TOKEN to a secret of at least 16 characters (openssl rand -hex 24 makes one)}
      HANDBENCH_ALLOWED_HOSTS: ${HANDBENCH_ALLOWED_HOSTS:-}
      HANDBENCH_CORS_ORIGIN: ${HANDBENCH_CORS_ORIGIN:-}
      HANDBENCH_MAX_UPLOAD_MB: ${HANDBENCH_MAX_UPLOAD_MB:-500}
    volumes:
      - dashboard:/dashboard:ro
      - handbench-data:/data
    healthcheck:
      test: ["CMD", "python", "-c", "import urllib.request; urllib.request.urlopen('http://127.0.0.1:8000/api/health')"]
      interval: 10s
      timeout: 5s
      retries: 5

volumes:
  dashboard:
  handbench-data:
