# One image for the three kbs services (reasoner, sim, controller); the command picks the role.
FROM python:3.11-slim
RUN apt-get update \
 && apt-get install -y --no-install-recommends libosmesa6 libgl1 graphviz openssl \
 && rm -rf /var/lib/apt/lists/*
RUN pip install --no-cache-dir uv
WORKDIR /kbs
COPY pyproject.toml uv.lock README.md ./
COPY kbs kbs
COPY protocol protocol
COPY reasoner reasoner
COPY controller controller
COPY sim sim
COPY robots robots
COPY theories theories
# the compiled core is built only where cargo is (not in this image: the Python engine runs)
COPY native native
RUN uv sync --frozen --no-dev
ENV PATH="/kbs/.venv/bin:${PATH}" MUJOCO_GL=osmesa PYTHONUNBUFFERED=1
ENTRYPOINT ["kbs"]
CMD ["--help"]
