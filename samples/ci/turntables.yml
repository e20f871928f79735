# Turntables of every asset in a repository, checked against the approved frames (goldens) it holds.
#
# Copy to .github/workflows/turntables.yml in the repository that holds the assets: it needs nothing
# else there (no requirements file, no Python package of its own). The env block names the layout:
#   assets/**/*.usd*              the assets; the glob finds them and leaves out the layers that are
#                                 parts of another (sublayered geometry and material layers, variant
#                                 layers); or name them in a manifest (--manifest assets.toml)
#   goldens/NAME/NAME.0001.png    the approved frames, one folder per asset (a/model/ where two assets
#                                 share a file name), with NAME.golden.json, the options they were made with
#
# Installing hierusd (HIERUSD below): pip installs it from its git repository at one commit. Pin the full
# 40-character commit hash, never a branch: the goldens are only as stable as the renderer that made them,
# and the hash is part of the kernel cache's key. Or build a wheel once and commit it to this repository:
#     python -m pip wheel --no-deps --wheel-dir tools/ /path/to/hierusd
# and set HIERUSD to its path, e.g. "./tools/hierusd-0.1.0-py3-none-any.whl".
#
# Each push to main and each pull request renders the turntables in 3 parallel shards (assets sorted by
# name, dealt round-robin); each shard writes its review (report/index.html: golden | new | difference of
# every failing frame, every asset's contact sheet) and uploads it, writes the summary to the job's
# summary page, and fails when a frame differs from its golden or a stage cannot be read. Approving new
# frames: run this workflow by hand with update_goldens ticked, download new-goldens, look at the report,
# and commit the folder as goldens/.
name: turntables

on:
  push:
    branches: [main]
  pull_request:
  workflow_dispatch:
    inputs:
      update_goldens:
        description: "Render new goldens (uploaded as an artifact for review) instead of checking"
        type: boolean
        default: false

permissions:
  contents: read

# a newer push to the same branch or pull request replaces a run still going
concurrency:
  group: turntables-${{ github.ref }}
  cancel-in-progress: true

env:
  HIERUSD: "hierusd @ git+https://github.com/OWNER/hierusd@0123456789abcdef0123456789abcdef01234567"
  ASSETS: "assets/**/*.usd*"  # quoted: hierusd expands the glob itself
  GOLDENS: "goldens"
  FRAMES: "36"
  SIZE: "512x512"
  SHARDS: "3"  # the length of matrix.shard below
  # numba's compiled rasteriser kernels (from a cold cache a job compiles them for 10-20 s), kept in the Actions cache
  NUMBA_CACHE_DIR: ${{ github.workspace }}/.numba-cache

jobs:
  turntables:
    name: turntables (shard ${{ matrix.shard }})
    if: ${{ !inputs.update_goldens }}
    runs-on: ubuntu-latest
    strategy:
      fail-fast: false
      matrix:
        shard: [1, 2, 3]
    steps:
      - uses: actions/checkout@11bd71901bbe5b1630ceea73d27597364c9af683  # v4.2.2
        with:
          persist-credentials: false
      - uses: actions/setup-python@a26af69be951a213d495a4c3e4e4022e16d87065  # v5.6.0
        id: python
        with:
          python-version: "3.11"
      - name: Install hierusd
        id: hierusd
        run: |
          python -m pip install "$HIERUSD"
          echo "version=$(hierusd --version | cut -d' ' -f2)-$(printf %s "$HIERUSD" | sha256sum | cut -c1-12)" >> "$GITHUB_OUTPUT"
      # every shard restores the kernels; only shard 1 saves them (below), so the shards never race for the key
      - name: Restore the compiled kernels
        id: kernels
        uses: actions/cache/restore@5a3ec84eff668545956fd18022155c47e93e2684  # v4.2.3
        with:
          path: .numba-cache
          key: hierusd-numba-${{ runner.os }}-py${{ steps.python.outputs.python-version }}-${{ steps.hierusd.outputs.version }}
      - name: Render turntables and compare with the goldens
        env:
          SHARD: ${{ matrix.shard }}
        run: |
          mkdir -p out
          hierusd turntable "$ASSETS" -o out/turntables --frames "$FRAMES" --size "$SIZE" \
            --golden "$GOLDENS" --jobs 2 --timeout 600 --shard "$SHARD/$SHARDS" \
            --report out/report --junit out/junit.xml --json > out/summary.json
      - name: Write the summary
        if: always()
        run: |
          if [ -f out/report/summary.md ]; then cat out/report/summary.md >> "$GITHUB_STEP_SUMMARY"; fi
      # saved even when a golden check failed (if: always()), so a failing pull request still keeps the kernels
      - name: Save the compiled kernels
        if: always() && matrix.shard == 1 && steps.kernels.outputs.cache-hit != 'true'
        uses: actions/cache/save@5a3ec84eff668545956fd18022155c47e93e2684  # v4.2.3
        with:
          path: .numba-cache
          key: ${{ steps.kernels.outputs.cache-primary-key }}
      - name: Upload the review
        if: always()
        uses: actions/upload-artifact@ea165f8d65b6e75b540449e92b4886f43607fa02  # v4.6.2
        with:
          name: turntables-shard-${{ matrix.shard }}
          if-no-files-found: warn
          path: |
            out/report/
            out/junit.xml
            out/summary.json
            out/turntables/**/*.turntable.usda
            out/turntables/**/*.turntable.json

  update-goldens:
    name: render new goldens
    if: ${{ inputs.update_goldens }}
    runs-on: ubuntu-latest
    steps:
      - uses: actions/checkout@11bd71901bbe5b1630ceea73d27597364c9af683  # v4.2.2
        with:
          persist-credentials: false
      - uses: actions/setup-python@a26af69be951a213d495a4c3e4e4022e16d87065  # v5.6.0
        id: python
        with:
          python-version: "3.11"
      - name: Install hierusd
        id: hierusd
        run: |
          python -m pip install "$HIERUSD"
          echo "version=$(hierusd --version | cut -d' ' -f2)-$(printf %s "$HIERUSD" | sha256sum | cut -c1-12)" >> "$GITHUB_OUTPUT"
      - name: Restore the compiled kernels
        uses: actions/cache/restore@5a3ec84eff668545956fd18022155c47e93e2684  # v4.2.3
        with:
          path: .numba-cache
          key: hierusd-numba-${{ runner.os }}-py${{ steps.python.outputs.python-version }}-${{ steps.hierusd.outputs.version }}
      - name: Render new goldens
        run: |
          mkdir -p out
          hierusd turntable "$ASSETS" -o out/turntables --frames "$FRAMES" --size "$SIZE" \
            --golden new-goldens --update-golden --jobs 2 --report out/report
      - name: Upload the new goldens for review (commit them as goldens/ if they look right)
        uses: actions/upload-artifact@ea165f8d65b6e75b540449e92b4886f43607fa02  # v4.6.2
        with:
          name: new-goldens
          path: |
            new-goldens/
            out/report/
