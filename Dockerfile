# isph_mpi test image: the same set-up script as the README (tools/setup.sh).
#   docker build -t isph_mpi .      (first build compiles PETSc: about 25-30 minutes on 2 cores)
#   docker run --rm isph_mpi        (runs the test suite on 2 ranks)
FROM python:3.11-slim-bookworm
RUN apt-get update -qq && apt-get install -y -qq --no-install-recommends build-essential git \
    && rm -rf /var/lib/apt/lists/*
WORKDIR /opt/isph_mpi
COPY . .
ENV ISPH_WHEELS=/opt/wheels
RUN tools/setup.sh
CMD ["tools/test.sh"]
