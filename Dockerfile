# The ground-control service. Build: docker build -t swarm-recovery .
# Run beside a simulator or autopilots on the host (Linux):
#   docker run --rm --network host -e RECOVERY_MAVLINK_URLS=udpout:127.0.0.1:14560 swarm-recovery
# The service binds 127.0.0.1 by default; with a port mapping instead of host networking, set
# RECOVERY_HOST=0.0.0.0 (and RECOVERY_API_TOKEN) and publish the port: -p 127.0.0.1:8000:8000.
FROM python:3.11-slim

ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    MPLBACKEND=Agg \
    RECOVERY_DATABASE_PATH=/data/recovery.sqlite3

WORKDIR /app
COPY pyproject.toml README.md ./
COPY planner ./planner
COPY links ./links
COPY sim ./sim
COPY gcs ./gcs
RUN pip install --no-cache-dir . \
    && useradd --create-home --uid 10001 recovery \
    && mkdir -p /data && chown recovery:recovery /data

USER recovery
VOLUME ["/data"]
EXPOSE 8000
CMD ["recovery", "serve"]
