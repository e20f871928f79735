# Turntables of every asset in a folder, checked against approved (golden) frames.
#
# Copy to .github/workflows/turntables.yml in the repository that holds the assets.
# Layout it expects (change the env block below to match yours):
#   assets/**/*.usd[a|c|z]        the assets
#   goldens/NAME/NAME.0001.png ... the approved frames, one folder per asset
#                                  (make them with the "update-goldens" job below)
# Each push renders the turntables in 3 parallel shards; each shard uploads its
# contact sheets, GIFs, difference images and JUnit report as artifacts, and the
# job fails when a frame differs from its golden or an asset cannot be rendered.
name: turntables

on:
  push:
  pull_request:
  workflow_dispatch:
    inputs:
      update_goldens:
        description: "Render new goldens (uploaded as an artifact for review) instead of checking"
        type: boolean
        default: false

env:
  HIERUSD: "hierusd"            # pip requirement for hierusd (a version pin, a wheel path, or ".")
  ASSETS: "assets/**/*.usd*"     # glob of the stages to turn (quoted: hierusd expands it)
  GOLDENS: "goldens"
  FRAMES: "36"
  SIZE: "512x512"
  # numba's compiled rasteriser kernels, kept between runs (compiling them takes ~35 s per job;
  # hierusd drops cached kernels made from another version of its source, numba those made for
  # another CPU, so a stale cache costs only the compile it would have cost anyway)
  NUMBA_CACHE_DIR: ${{ github.workspace }}/.numba-cache

jobs:
  turntables:
    if: ${{ !inputs.update_goldens }}
    runs-on: ubuntu-latest
    strategy:
      fail-fast: false
      matrix:
        shard: [1, 2, 3]
    steps:
      - uses: actions/checkout@v4
      - uses: actions/setup-python@v5
        with:
          python-version: "3.11"
          cache: pip
      - name: Install hierusd
        run: python -m pip install "$HIERUSD"
      - name: Restore the compiled kernels
        uses: actions/cache@v4
        with:
          path: .numba-cache
          key: hierusd-numba-${{ runner.os }}-py3.11-${{ env.HIERUSD }}-${{ github.run_id }}
          restore-keys: hierusd-numba-${{ runner.os }}-py3.11-${{ env.HIERUSD }}-
      - name: Render turntables and compare with the goldens
        run: |
          mkdir -p out
          hierusd turntable "$ASSETS" -o out/turntables --frames "$FRAMES" --size "$SIZE" \
            --gif --sheet --golden "$GOLDENS" --jobs 2 --timeout 600 --shard ${{ matrix.shard }}/3 \
            --junit out/junit-${{ matrix.shard }}.xml --json > out/summary-${{ matrix.shard }}.json
      - name: Upload contact sheets, GIFs, diffs and reports
        if: always()
        uses: actions/upload-artifact@v4
        with:
          name: turntables-shard-${{ matrix.shard }}
          if-no-files-found: warn
          path: |
            out/turntables/**/*.sheet.png
            out/turntables/**/*.gif
            out/turntables/**/*.diff.png
            out/turntables/**/*.turntable.usda
            out/turntables/**/*.turntable.json
            out/junit-*.xml
            out/summary-*.json

  update-goldens:
    if: ${{ inputs.update_goldens }}
    runs-on: ubuntu-latest
    steps:
      - uses: actions/checkout@v4
      - uses: actions/setup-python@v5
        with:
          python-version: "3.11"
          cache: pip
      - name: Install hierusd
        run: python -m pip install "$HIERUSD"
      - name: Restore the compiled kernels
        uses: actions/cache@v4
        with:
          path: .numba-cache
          key: hierusd-numba-${{ runner.os }}-py3.11-${{ env.HIERUSD }}-${{ github.run_id }}
          restore-keys: hierusd-numba-${{ runner.os }}-py3.11-${{ env.HIERUSD }}-
      - name: Render new goldens
        run: |
          hierusd turntable "$ASSETS" -o out/turntables --frames "$FRAMES" --size "$SIZE" --sheet \
            --golden new-goldens --update-golden --jobs 2
      - name: Upload the new goldens for review (commit them into goldens/ if they look right)
        uses: actions/upload-artifact@v4
        with:
          name: new-goldens
          path: |
            new-goldens/
            out/turntables/**/*.sheet.png
