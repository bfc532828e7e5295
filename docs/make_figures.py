"""The README's pictures: a frame of an episode GIF and the attention figure of the shipped MACD-RL model.

    python docs/make_figures.py          # writes docs/episode_frame.png and docs/attention.png

The shipped navigation N=6 MACD-RL model (the current design) at its own team size, on evaluation seed 1,000,000,
acting deterministically: kept edges bold orange, dropped in-range edges dashed grey.
"""

from __future__ import annotations

import pathlib
import tempfile

from PIL import Image

from sb3_macd import MACDPPO, make_vec_env
from sb3_macd.evaluation import EVAL_SEED
from sb3_macd.visualize import attention_plot, record_episode

HERE = pathlib.Path(__file__).resolve().parent
MODEL = HERE.parent / "models" / "navigation_n6_macd.zip"
ENV_KWARGS = {"n_agents": 6}


def main() -> None:
    model = MACDPPO.load(MODEL, env=make_vec_env("navigation", 1, **ENV_KWARGS), device="cpu")
    with tempfile.TemporaryDirectory() as folder:
        gif = pathlib.Path(folder) / "episode.gif"  # what `evaluate.py --render episode.gif` writes
        length = record_episode(model, "navigation", ENV_KWARGS, gif, seed=EVAL_SEED)
        frames = Image.open(gif)
        frames.seek(min(8, frames.n_frames - 1))  # a few steps in: agents spread, edges kept and dropped
        frames.convert("RGB").save(HERE / "episode_frame.png")
    attention_plot(model, "navigation", ENV_KWARGS, HERE / "attention.png", agent=0, seed=EVAL_SEED)
    print(f"episode of {length} steps -> {HERE / 'episode_frame.png'}, {HERE / 'attention.png'}")


if __name__ == "__main__":
    main()
