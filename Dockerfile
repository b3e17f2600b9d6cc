# The ground-control service. Build: docker build -t swarm-recovery .
# Run beside a simulator or autopilots on the host (Linux):
#   docker run --rm --network host -v recovery-data:/data \
#       -e RECOVERY_MAVLINK_URLS=udpout:127.0.0.1:14560 -e RECOVERY_API_TOKEN=secret swarm-recovery
# The service binds 127.0.0.1 by default; with a port mapping instead of host networking, set
# RECOVERY_HOST=0.0.0.0 (and RECOVERY_API_TOKEN) and publish the port: -p 127.0.0.1:8000:8000.
#
# /data holds the SQLite file. The service runs as uid 10001 (user "recovery"):
# - a named volume (-v recovery-data:/data) starts as a copy of the image's /data, owned by 10001: it works
#   as it is;
# - a bind mount (-v /srv/recovery:/data) keeps the host directory's owner, so either give it to uid 10001
#   (sudo chown 10001:10001 /srv/recovery) or run as its owner (--user "$(id -u):$(id -g)").
# An unwritable /data stops `recovery serve` at once with one line naming the file and the uid.
FROM python:3.11-slim

# MPLCONFIGDIR: writable whatever uid runs the container (--user), so matplotlib never warns about its cache.
ENV PYTHONDONTWRITEBYTECODE=1 \
    PYTHONUNBUFFERED=1 \
    PIP_NO_CACHE_DIR=1 \
    MPLBACKEND=Agg \
    MPLCONFIGDIR=/tmp/matplotlib \
    RECOVERY_DATABASE_PATH=/data/recovery.sqlite3

WORKDIR /app
COPY pyproject.toml README.md ./
COPY planner ./planner
COPY links ./links
COPY sim ./sim
COPY gcs ./gcs
# The bundled scenarios: installed by pip as data files (/usr/local/share/swarm-recovery/examples) and
# kept here too (/app/examples), e.g. for `docker run ... recovery plan /app/examples/swarm30_maneuvering.json`.
COPY examples ./examples
RUN pip install --no-cache-dir . \
    && useradd --create-home --uid 10001 recovery \
    && mkdir -p /data && chown recovery:recovery /data

USER recovery
VOLUME ["/data"]
EXPOSE 8000
# Liveness from inside the container, on loopback (the service binds 127.0.0.1 unless RECOVERY_HOST says
# otherwise; 0.0.0.0 includes loopback). Any answer other than 2xx from /health, or none, is unhealthy.
HEALTHCHECK --interval=30s --timeout=5s --start-period=30s --retries=3 \
    CMD ["python", "-c", "import os, urllib.request; urllib.request.urlopen('http://127.0.0.1:%s/health' % os.environ.get('RECOVERY_PORT', '8000'), timeout=4)"]
CMD ["recovery", "serve"]
