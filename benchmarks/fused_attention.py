"""How much a hand-fused attention kernel would save: one GAT hop, PyTorch vs ``fused_attention.c``.

    python benchmarks/fused_attention.py           # needs gcc; writes the "fused_attention" section of RESULTS.md
    python benchmarks/fused_attention.py --no-write

``GraphAttentionHop`` as sb3_macd runs it, against the same hop with its attention core (scores, masked
softmax, messages, and their backward) replaced by the C kernel, compiled here with
``gcc -O3 -march=native -ffast-math -fopenmp``. Projection, ELU, residual and LayerNorm stay PyTorch in both.
Forward + backward of one minibatch of 1,024 teams at N = 6 (256 at N = 29), hidden 64, 4 heads; median of
interleaved repeats, at 1 and 2 threads. Gradients are checked against autograd first. sb3_macd does not use
the kernel: this measures the headroom for the 2.5x throughput target of issue 3.
"""

from __future__ import annotations

import ctypes
import pathlib
import subprocess
import tempfile
import time

import numpy as np
import torch as th
import torch.nn.functional as F
from results_md import benchmark_parser, machine, publish

from sb3_macd.nn.scn import GraphAttentionHop

SOURCE = pathlib.Path(__file__).with_name("fused_attention.c")


def load_kernel(build_dir: pathlib.Path) -> ctypes.CDLL:
    library = build_dir / "libfused_attention.so"
    cmd = ["gcc", "-O3", "-march=native", "-ffast-math", "-fopenmp", "-shared", "-fPIC", str(SOURCE), "-o", str(library)]
    subprocess.run(cmd + ["-lm"], check=True)
    lib = ctypes.CDLL(str(library))
    ptr, i32, f32 = ctypes.c_void_p, ctypes.c_int, ctypes.c_float
    lib.attention_forward.argtypes = [i32] * 4 + [ptr] * 4 + [f32] + [ptr] * 3
    lib.attention_backward.argtypes = [i32] * 4 + [ptr] * 5 + [f32] + [ptr] * 6
    return lib


def fused_attention(lib: ctypes.CDLL):
    """An autograd function ``(z, mask, a_dst, a_src, slope) -> (agg, attention)`` backed by the C kernel."""

    class FusedAttention(th.autograd.Function):
        @staticmethod
        def forward(ctx, z, mask, a_dst, a_src, slope):
            z, mask, a_dst, a_src = (t.detach().contiguous() for t in (z, mask, a_dst, a_src))
            (bsz, n, _), (heads, head_dim) = z.shape, a_dst.shape
            assert n <= 64 and heads <= 16, "the kernel's stack buffers hold N <= 64 agents and 16 heads"
            agg, att, q = th.empty_like(z), th.empty(bsz, heads, n, n), th.empty(bsz, heads, n, n)
            args = (z, mask, a_dst, a_src)
            lib.attention_forward(
                bsz, n, heads, head_dim, *(t.data_ptr() for t in args), slope, agg.data_ptr(), att.data_ptr(), q.data_ptr()
            )
            ctx.save_for_backward(z, mask, a_dst, a_src, att, q)
            ctx.slope = slope
            ctx.mark_non_differentiable(att)
            return agg, att

        @staticmethod
        def backward(ctx, g_agg, _):
            z, mask, a_dst, a_src, att, q = ctx.saved_tensors
            (bsz, n, _), (heads, head_dim) = z.shape, a_dst.shape
            g_z, g_mask = th.empty_like(z), th.empty_like(mask)
            g_dst, g_src = th.empty(bsz, heads, head_dim), th.empty(bsz, heads, head_dim)
            inputs = (g_agg.contiguous(), z, mask, a_dst, a_src)
            outputs = (g_z, g_mask, g_dst, g_src)
            lib.attention_backward(
                bsz, n, heads, head_dim, *(t.data_ptr() for t in inputs), ctx.slope, att.data_ptr(), q.data_ptr(),
                *(t.data_ptr() for t in outputs),
            )  # fmt: skip
            return g_z, g_mask, g_dst.sum(0), g_src.sum(0), None

    return FusedAttention.apply


def main() -> None:
    parser = benchmark_parser(__doc__)
    parser.add_argument("--repeats", type=int, default=40)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as build_dir:
        lib = load_kernel(pathlib.Path(build_dir))
        attention = fused_attention(lib)
        gomp = ctypes.CDLL("libgomp.so.1")
        th.manual_seed(0)
        hop = GraphAttentionHop(64, 4)
        with th.no_grad():  # non-trivial LayerNorm parameters, so their gradients are checked too
            hop.norm.weight.uniform_(0.5, 1.5)
            hop.norm.bias.uniform_(-0.5, 0.5)

        def fused_hop(h, mask):
            agg, att = attention(hop.proj(h), mask, hop.att_dst, hop.att_src, hop.negative_slope)
            return hop.norm(h + F.elu(agg)), att

        lines = [
            "## A hand-fused attention kernel (`benchmarks/fused_attention.py`)",
            "",
            "One `GraphAttentionHop` (hidden 64, 4 heads), forward + backward, PyTorch as sb3_macd runs it vs the",
            "attention core in `benchmarks/fused_attention.c` (gcc -O3 -march=native -ffast-math, OpenMP over graphs);",
            f"median of {args.repeats} interleaved repeats, on {machine()}. Max relative gradient error vs autograd in",
            "the last column. sb3_macd does not use the kernel.",
            "",
            "| N | teams | threads | PyTorch ms | fused ms | speed-up | max rel. grad error |",
            "|---|---|---|---|---|---|---|",
        ]
        for n, bsz in ((6, 1024), (29, 256)):
            h = th.randn(bsz, n, 64, requires_grad=True)
            mask = th.maximum((th.rand(bsz, n, n) > 0.5).float(), th.eye(n)).requires_grad_()
            g = th.randn(bsz, n, 64)
            params = [h, mask, *hop.parameters()]
            reference = th.autograd.grad((hop(h, mask)[0] * g).sum(), params)
            fused = th.autograd.grad((fused_hop(h, mask)[0] * g).sum(), params)
            error = max(((r - f).abs().max() / r.abs().max().clamp_min(1e-12)).item() for r, f in zip(reference, fused))
            for threads in (1, 2):
                th.set_num_threads(threads)
                gomp.omp_set_num_threads(threads)
                times = {"torch": [], "fused": []}
                for _ in range(args.repeats):
                    for name, fn in (("torch", hop), ("fused", fused_hop)):
                        start = time.perf_counter()
                        (fn(h, mask)[0] * g).sum().backward()
                        times[name].append(time.perf_counter() - start)
                ms = {k: 1e3 * float(np.median(v)) for k, v in times.items()}
                lines.append(
                    f"| {n} | {bsz} | {threads} | {ms['torch']:.2f} | {ms['fused']:.2f} | {ms['torch'] / ms['fused']:.2f}x | "
                    f"{error:.1e} |"
                )
    publish("fused_attention", lines, write=not args.no_write, check=args.check)


if __name__ == "__main__":
    main()
