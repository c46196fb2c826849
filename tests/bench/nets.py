"""Inference time of one style U-Net on one 640² frame: width 8 and 4, fp32 and bf16 autocast.

    .venv/bin/python -m tests.bench.nets      # 1 torch thread, median of 3 after a warm-up

Prints seconds per frame for each setting and whether torch has native bf16 on this CPU.
"""

from __future__ import annotations

import time


def main() -> None:
    import numpy as np
    import torch

    from tasks.style.style_net import bf16_native, build
    from tasks.style.style_training import infer, prepare_for_inference
    from tasks.style.train_texture import StyleTrainParams

    torch.set_num_threads(1)
    print(f"native bf16: {bf16_native()}; torch {torch.__version__}")
    x = np.random.default_rng(0).uniform(-1, 1, (1, 6, 640, 640)).astype(np.float32)
    x[:, 3] = 1
    for width in (8, 4):
        net = prepare_for_inference(build(**StyleTrainParams(width=width).net_config()).eval())
        for bf16 in (False, True):
            infer(net, x, bf16=bf16)
            times = []
            for _ in range(3):
                t = time.perf_counter()
                infer(net, x, bf16=bf16)
                times.append(time.perf_counter() - t)
            print(f"width {width}, {'bf16' if bf16 else 'fp32'}: {sorted(times)[1]:.3f} s per 640² frame (one net)")


if __name__ == "__main__":
    main()
