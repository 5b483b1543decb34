# The hypoflow stack for hosts with Docker: the same Debian 13 packages as ./in-env uses.
#   docker build -t hypoflow .
#   docker run --rm hypoflow                      # the steady-state demo
#   docker run --rm hypoflow pytest               # the tests
#   docker run --rm -v "$PWD":/opt/hypoflow hypoflow hypoflow steady --json   # a working checkout
FROM debian:trixie-slim

COPY stack/packages.txt /tmp/packages.txt
RUN apt-get update \
 && grep -v -e '^\s*#' -e '^\s*$' /tmp/packages.txt \
    | xargs apt-get install -y --no-install-recommends \
 && rm -rf /var/lib/apt/lists/* /tmp/packages.txt

COPY . /opt/hypoflow
WORKDIR /opt/hypoflow
# editable, so that a checkout mounted over /opt/hypoflow is the code that runs
RUN pip install --break-system-packages --no-deps --no-build-isolation -e .

# ./in-env finds DOLFINx 0.9 here and runs natively (PYTHONPATH, and the MPI settings for root)
ENTRYPOINT ["/opt/hypoflow/in-env"]
CMD ["python3", "demos/demo_steady_state.py"]
