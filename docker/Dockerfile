# rlpomcp image for a Ray cluster (head and workers use the same image).
#   docker build -f docker/Dockerfile -t rlpomcp:0.1.0 .
# torch is pinned to the CPU build: an unpinned torch pulls a multi-GB CUDA build.
FROM rayproject/ray:2.60.0-py311-cpu

ARG TORCH_INDEX=https://download.pytorch.org/whl/cpu
WORKDIR /home/ray/rlpomcp
COPY --chown=ray:users pyproject.toml README.md ./
COPY --chown=ray:users rlpomcp ./rlpomcp
COPY --chown=ray:users tune_configs ./tune_configs
RUN pip install --no-cache-dir "torch==2.13.0" --index-url "${TORCH_INDEX}" \
 && pip install --no-cache-dir -e .
ENV RLPOMCP_STORE=/home/ray/rlpomcp/corpus
CMD ["rlpomcp", "--help"]
