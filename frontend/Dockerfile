# Builds the dashboard and copies it into the `dashboard` volume (see docker-compose.yml).
# Build context: the repository root (the build reads shared/openapi.json and shared/algorithms.json).
FROM node:20-bookworm-slim AS build
WORKDIR /src
COPY shared/ shared/
COPY frontend/package.json frontend/package-lock.json frontend/
RUN cd frontend && npm ci --no-audit --no-fund
COPY frontend/ frontend/
RUN cd frontend && npm run build

FROM busybox:1.36
COPY --from=build /src/frontend/dist /dist
CMD ["sh", "-c", "rm -rf /dashboard/* && cp -r /dist/. /dashboard/ && echo dashboard copied"]
