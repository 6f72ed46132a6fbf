# A small CPU image: urbanexp with the CPU build of torch; `docker run IMAGE` prints the CLI help.
FROM python:3.11-slim
ENV PIP_NO_CACHE_DIR=1 PYTHONDONTWRITEBYTECODE=1 SDL_VIDEODRIVER=offscreen
# pango for weasyprint's report.pdf
RUN apt-get update && apt-get install -y --no-install-recommends libpango-1.0-0 libpangoft2-1.0-0 \
 && rm -rf /var/lib/apt/lists/*
WORKDIR /opt/urbanexp
COPY pyproject.toml README.md constraints.txt ./
COPY urbanexp ./urbanexp
RUN pip install --index-url https://download.pytorch.org/whl/cpu "torch==2.13.0" \
 && pip install -c constraints.txt .
WORKDIR /work
ENTRYPOINT ["urbanexp"]
CMD ["--help"]
