# Turntables of every asset in a repository, checked against its goldens: the GitLab CI form of
# turntables.yml (read that file's header for the layout and how to pin hierusd).
#
# Copy to .gitlab-ci.yml in the repository that holds the assets. Three parallel jobs each render one
# shard (CI_NODE_INDEX of CI_NODE_TOTAL); each keeps its review (out/report/index.html) as an artifact
# and hands the JUnit report to the merge request page. numba's compiled kernels are kept in the cache,
# saved even when a golden check fails (when: always), keyed by the Python version and HIERUSD_KEY:
# change HIERUSD_KEY whenever HIERUSD changes. The jobs of one pipeline save the same kernels, so the
# last one to save wins without harm.
variables:
  HIERUSD: "hierusd @ git+https://github.com/OWNER/hierusd@0123456789abcdef0123456789abcdef01234567"
  HIERUSD_KEY: "0.1.0-0123456789ab"
  ASSETS: "assets/**/*.usd*"
  GOLDENS: "goldens"
  FRAMES: "36"
  SIZE: "512x512"
  NUMBA_CACHE_DIR: "$CI_PROJECT_DIR/.numba-cache"

turntables:
  image: python:3.11
  parallel: 3
  rules:
    - if: $UPDATE_GOLDENS != "true"
  cache:
    key: "hierusd-numba-py3.11-$HIERUSD_KEY"
    paths:
      - .numba-cache/
    when: always
  script:
    - python -m pip install "$HIERUSD"
    - mkdir -p out
    - hierusd turntable "$ASSETS" -o out/turntables --frames "$FRAMES" --size "$SIZE"
      --golden "$GOLDENS" --jobs 2 --timeout 600 --shard "$CI_NODE_INDEX/$CI_NODE_TOTAL"
      --report out/report --junit out/junit.xml --json > out/summary.json
  artifacts:
    when: always
    expose_as: "turntable review"
    paths:
      - out/report/
      - out/summary.json
    reports:
      junit: out/junit.xml

# run a pipeline with UPDATE_GOLDENS=true to render new goldens; commit new-goldens/ as goldens/
update-goldens:
  image: python:3.11
  rules:
    - if: $UPDATE_GOLDENS == "true"
  cache:
    key: "hierusd-numba-py3.11-$HIERUSD_KEY"
    paths:
      - .numba-cache/
    policy: pull
  script:
    - python -m pip install "$HIERUSD"
    - hierusd turntable "$ASSETS" -o out/turntables --frames "$FRAMES" --size "$SIZE"
      --golden new-goldens --update-golden --jobs 2 --report out/report
  artifacts:
    paths:
      - new-goldens/
      - out/report/
