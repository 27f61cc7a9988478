#!/usr/bin/env bash
# The hand detector's models for training/egovideo_labels: MediaPipe's palm detection and hand
# landmark networks, as shipped in the PyPI wheel mediapipe==0.10.21, converted to ONNX. Idempotent:
# every step is skipped when its output exists. Nothing lands in the checkout (the models are
# another project's binaries: never commit them or their converted copies).
#
#   scripts/hand_models.sh          download the wheel, build the converter venv, convert
#   scripts/hand_models.sh path     print the folder the ONNX files are in
#
# Output: $AFFGRASP_HAND_MODELS (default $AFFGRASP_CACHE/hand_models, AFFGRASP_CACHE defaulting
# to ~/.cache/affgrasp) holding palm_detection_{lite,full}.onnx, hand_landmark_{lite,full}.onnx
# and SHA256SUMS (of the .tflite inputs and the .onnx outputs). egovideo_labels looks there by
# default (`--hand-models DIR` or AFFGRASP_HAND_MODELS to point elsewhere).
#
# Converter: tf2onnx 1.17.0 on tensorflow-cpu 2.22.0 (a ~1.6 GB venv under the cache; a few minutes
# the first time). The light converter tflite2onnx 0.4.1 was tried first: it converts the landmark
# model but fails on the palm model (IndexError in its layout pass), so it is not used. Too heavy
# for CI: scripts/test.sh does not run this; the test on the real models skips when they are absent.
set -euo pipefail
cache="${AFFGRASP_CACHE:-$HOME/.cache/affgrasp}"
out="${AFFGRASP_HAND_MODELS:-$cache/hand_models}"
log() { printf '[hand_models] %s\n' "$*" >&2; }

if [ "${1:-}" = "path" ]; then
    echo "$out"
    exit 0
fi

models=(palm_detection/palm_detection_lite palm_detection/palm_detection_full
        hand_landmark/hand_landmark_lite hand_landmark/hand_landmark_full)
done_all=1
for m in "${models[@]}"; do
    [ -f "$out/$(basename "$m").onnx" ] || done_all=0
done
if [ "$done_all" = 1 ] && [ -f "$out/SHA256SUMS" ]; then
    log "already converted: $out"
    exit 0
fi

python_bin="${AFFGRASP_BASE_PYTHON:-python3}"
pyver="$("$python_bin" -c 'import sys; print(f"{sys.version_info[0]}.{sys.version_info[1]}")')"
if [ "$pyver" != "3.11" ]; then
    log "the pinned tensorflow-cpu and mediapipe wheels are for CPython 3.11; $python_bin is $pyver"
    exit 1
fi
pins=(tf2onnx==1.17.0 tensorflow-cpu==2.22.0 onnx==1.23.2 numpy==2.4.6 protobuf==7.37.0
      flatbuffers==26.12.11)
key="$(printf '%s\n' "${pins[@]}" "$pyver" | sha256sum | cut -c1-12)"
venv="$cache/hand-convert-venv-$key"
if [ ! -f "$venv/.complete" ]; then
    log "building the converter venv $venv (${pins[*]})"
    rm -rf "$venv"
    mkdir -p "$cache"
    "$python_bin" -m venv "$venv"
    "$venv/bin/pip" install -q --disable-pip-version-check "${pins[@]}"
    touch "$venv/.complete"
fi

mkdir -p "$out/wheel" "$out/tflite"
wheel="$out/wheel/mediapipe-0.10.21-cp311-cp311-manylinux_2_28_x86_64.whl"
if [ ! -f "$wheel" ]; then
    log "downloading mediapipe==0.10.21 (the wheel only, no dependencies)"
    "$venv/bin/pip" download -q --disable-pip-version-check --no-deps --only-binary=:all: \
        --python-version 3.11 --platform manylinux_2_28_x86_64 -d "$out/wheel" mediapipe==0.10.21
fi
for m in "${models[@]}"; do
    name="$(basename "$m")"
    if [ ! -f "$out/tflite/$name.tflite" ]; then
        "$venv/bin/python" - "$wheel" "mediapipe/modules/$m.tflite" "$out/tflite/$name.tflite" <<'EOF'
import sys, zipfile
with zipfile.ZipFile(sys.argv[1]) as z, open(sys.argv[3], "wb") as f:
    f.write(z.read(sys.argv[2]))
EOF
    fi
    if [ ! -f "$out/$name.onnx" ]; then
        log "converting $name"
        "$venv/bin/python" -m tf2onnx.convert --tflite "$out/tflite/$name.tflite" \
            --output "$out/$name.onnx.part" --opset 17 >"$out/$name.convert.log" 2>&1 \
            || { log "conversion failed: see $out/$name.convert.log"; exit 1; }
        mv "$out/$name.onnx.part" "$out/$name.onnx"
    fi
done
(cd "$out" && sha256sum tflite/*.tflite ./*.onnx >SHA256SUMS)
log "done: $out"
cat "$out/SHA256SUMS" >&2
