# rlpomcp image for a Ray cluster: head and workers run the same image (README "On a cluster").
#   CPU:  docker build -f docker/Dockerfile -t registry.example.com/rlpomcp:0.1.0 .
#   GPU learner (scale.num_gpus_per_learner: 1):
#         docker build -f docker/Dockerfile --build-arg RAY_VARIANT=gpu \
#             --build-arg TORCH_INDEX=https://download.pytorch.org/whl/cu128 -t registry.example.com/rlpomcp:0.1.0-gpu .
# Dependencies are installed at the exact versions the tests passed with (docker/constraints.txt, made by
# docker/lock.py); torch comes from the CPU index unless TORCH_INDEX says otherwise (an unpinned index pulls a
# multi-GB CUDA build). The build context is what .dockerignore lets through (pyproject, README, the package,
# tune_configs, the constraints): no .venv, mlruns/ or runs/.
ARG RAY_VERSION=2.60.0
ARG RAY_VARIANT=cpu
FROM rayproject/ray:${RAY_VERSION}-py311-${RAY_VARIANT}

ARG TORCH_INDEX=https://download.pytorch.org/whl/cpu
WORKDIR /home/ray/rlpomcp
COPY --chown=ray:users docker/constraints.txt ./docker/constraints.txt
RUN pip install --no-cache-dir --index-url "${TORCH_INDEX}" --constraint docker/constraints.txt torch
COPY --chown=ray:users pyproject.toml README.md ./
COPY --chown=ray:users rlpomcp ./rlpomcp
COPY --chown=ray:users tune_configs ./tune_configs
# Editable: `rlpomcp experiment NAME` finds tune_configs/ beside the package.
RUN pip install --no-cache-dir --constraint docker/constraints.txt -e . \
 && rlpomcp --version \
 && python -m rlpomcp --version
ENV RLPOMCP_STORE=/home/ray/rlpomcp/corpus
HEALTHCHECK --interval=60s --timeout=30s --retries=3 CMD ["rlpomcp", "--version"]
CMD ["rlpomcp", "--help"]
