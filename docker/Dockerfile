# colonyd on Debian 12, built by the same script CI runs (scripts/setup) and started by the
# same script a user runs (scripts/serve). Not built here (no Docker engine on this machine);
# kept on the tested scripts instead.
FROM debian:12
WORKDIR /opt/colony
COPY . .
RUN scripts/setup && rm -rf /var/lib/apt/lists/*
ENV PATH=/opt/colony/build/bin:$PATH \
    COLONYD_HOST=0.0.0.0 \
    COLONYD_DATA=/data
VOLUME /data
EXPOSE 8080
HEALTHCHECK --interval=30s --timeout=3s CMD ["bash", "-c", "exec 3<>/dev/tcp/127.0.0.1/8080 && printf 'GET /health HTTP/1.0\\r\\n\\r\\n' >&3 && grep -q '\"ok\"' <&3"]
# SIGTERM drains: running jobs finish (compose caps it with --drain-seconds below its grace
# period); jobs stopped by the cap are re-queued in /data.
STOPSIGNAL SIGTERM
ENTRYPOINT ["scripts/serve"]
CMD []
