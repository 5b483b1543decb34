# The hypoflow stack for hosts with Docker: the same Debian 13 packages (and pinned pip tools) as
# ./in-env uses.
#   docker build -t hypoflow .
#   docker run --rm hypoflow                      # the steady-state demo
#   docker run --rm hypoflow pytest               # the tests
#   docker run --rm -u "$(id -u):$(id -g)" -v "$PWD":/opt/hypoflow hypoflow hypoflow steady --json
#                                                 # a working checkout's code, as yourself
#   docker run --rm -u "$(id -u):$(id -g)" -v "$PWD":/work -w /work hypoflow \
#     hypoflow solve --out results/a              # outputs in the current directory
#   docker run --rm -u "$(id -u):$(id -g)" hypoflow mpirun -n 2 hypoflow solve --medium viscous --h 0.3
#                                                 # MPI inside the container
# Any uid works (-u): HOME, and with it the form compiler's cache, is a directory all may write.
# Without -u the container runs as root, and files it writes into a mounted directory are root's.
# More: docs/install.md.
FROM debian:trixie-slim

COPY stack/packages.txt stack/pip.txt /tmp/
RUN apt-get update \
 && grep -v -e '^\s*#' -e '^\s*$' /tmp/packages.txt \
    | DEBIAN_FRONTEND=noninteractive xargs apt-get install -y --no-install-recommends \
 && apt-get clean \
 && rm -rf /var/lib/apt/lists/* \
 && pip install --break-system-packages --no-cache-dir --root-user-action=ignore -r /tmp/pip.txt \
 && rm /tmp/packages.txt /tmp/pip.txt

# HOME (FFCx/DOLFINx JIT cache in $HOME/.cache/fenics, matplotlib's config) for any uid, also one
# without a passwd entry; one machine for MPI: shared memory between ranks, no UCX/TCP probing
# (./in-env adds the run-as-root permission when the uid is 0); the basic topology component,
# since treematch's MPI_Dist_graph_create deadlocks at random in Open MPI 5.0 (see ./in-env).
ENV HOME=/home/hypoflow \
    OMPI_MCA_pml=ob1 OMPI_MCA_btl=self,sm OMPI_MCA_osc=^ucx OMPI_MCA_topo=basic \
    PRTE_MCA_rmaps_default_mapping_policy=:oversubscribe
RUN mkdir -m 1777 /home/hypoflow

COPY . /opt/hypoflow
WORKDIR /opt/hypoflow
# editable, so that a checkout mounted over /opt/hypoflow is the code that runs
RUN pip install --break-system-packages --no-deps --no-build-isolation --no-cache-dir -e . \
 && rm -rf build

# ./in-env finds DOLFINx 0.9 here and runs natively (PYTHONPATH, and the MPI settings for root)
ENTRYPOINT ["/opt/hypoflow/in-env"]
CMD ["python3", "demos/demo_steady_state.py"]
