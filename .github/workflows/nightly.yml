# The scheduled validation (README "Scheduled runs"): scripts/nightly runs
# `talus validate --suite full` against the stored references every night
# and fails the job on a regression (exit 1) or an error (exit 2). The
# history CSV is carried from run to run in the Actions cache (a new one
# starts when reference/thresholds.toml changes, as its metrics may have);
# the report, JUnit file and history are uploaded whatever the outcome.
# A second step runs the whole contact suite on the GPU engine (lavapipe
# on the runner), too long for scripts/test, which runs its normal impacts.
name: nightly

on:
  schedule:
    - cron: '17 3 * * *'
  workflow_dispatch:

permissions:
  contents: read

# One run at a time: two would each restore and save the same history.
concurrency:
  group: nightly
  cancel-in-progress: false

jobs:
  validate:
    runs-on: ubuntu-latest
    timeout-minutes: 120
    steps:
      - uses: actions/checkout@v4

      - uses: dtolnay/rust-toolchain@stable
        with:
          components: clippy, rustfmt

      - name: Cache cargo and target
        uses: actions/cache@v4
        with:
          path: |
            ~/.cargo/registry
            ~/.cargo/git
            target
          key: cargo-${{ runner.os }}-${{ hashFiles('Cargo.lock') }}
          restore-keys: cargo-${{ runner.os }}-

      # The newest saved history (prefix match); none on the first run.
      - name: Restore the validation history
        id: history
        uses: actions/cache/restore@v4
        with:
          path: nightly-out/history.csv
          key: talus-history-${{ hashFiles('reference/thresholds.toml') }}-${{ github.run_id }}-${{ github.run_attempt }}
          restore-keys: talus-history-${{ hashFiles('reference/thresholds.toml') }}-

      - name: scripts/nightly nightly-out
        run: scripts/nightly nightly-out

      - name: scripts/nightly nightly-contact --suite contact --engine gpu
        if: always()
        run: scripts/nightly nightly-contact --suite contact --engine gpu

      # Saved when the validation failed too: a regression's row is history.
      - name: Save the validation history
        if: always() && hashFiles('nightly-out/history.csv') != ''
        uses: actions/cache/save@v4
        with:
          path: nightly-out/history.csv
          key: ${{ steps.history.outputs.cache-primary-key }}

      - name: Upload the report
        if: always()
        uses: actions/upload-artifact@v4
        with:
          name: nightly-report
          # latest is a symlink to the report folder: uploaded once, not twice.
          path: |
            nightly-out/
            !nightly-out/latest
            nightly-contact/
            !nightly-contact/latest
          if-no-files-found: warn
          retention-days: 30
