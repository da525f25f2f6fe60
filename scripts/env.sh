# Sourced by the other scripts: environment for building and running granpack.
# OpenMPI refuses to run as root without these; CI and these machines run as root.
export OMPI_ALLOW_RUN_AS_ROOT=1
export OMPI_ALLOW_RUN_AS_ROOT_CONFIRM=1
# Parallel HDF5 (also in .cargo/config.toml, repeated for builds started elsewhere).
export HDF5_DIR=/usr/lib/x86_64-linux-gnu/hdf5/openmpi
# More ranks than cores (CI has 2) must still start.
export OMPI_MCA_rmaps_base_oversubscribe=1
ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
export ROOT
