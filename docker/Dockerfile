# The engine on Debian 12, built by the same script CI runs (scripts/setup).
# Not built here (no Docker engine on this machine); kept on the tested scripts instead.
FROM debian:12
WORKDIR /opt/colony
COPY . .
RUN scripts/setup && rm -rf /var/lib/apt/lists/*
ENV PATH=/opt/colony/build/bin:$PATH
VOLUME /data
WORKDIR /data
ENTRYPOINT ["colony"]
CMD ["--help"]
