# The same Debian 12 base the README targets. Build: docker build -f docker/Dockerfile -t argraph .
# Run the demo: docker run --rm --shm-size=1g -v "$PWD/out:/src/out" argraph
FROM debian:12
ENV DEBIAN_FRONTEND=noninteractive
RUN apt-get update -q && apt-get install -y -q --no-install-recommends make ca-certificates git \
    && rm -rf /var/lib/apt/lists/*
WORKDIR /src
COPY scripts/install-deps.sh scripts/requirements.txt scripts/
RUN bash scripts/install-deps.sh build
COPY . .
RUN make build
CMD ["make", "demo"]
