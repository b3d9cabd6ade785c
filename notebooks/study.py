# %% [markdown]
# # A study: Table 12.2 and Figure 12.1 from a sweep folder
#
# `lmpflow.study` runs (or reuses) a sweep and analyses its finished branches; the report's
# functions turn them into the chapter's table and figure. The shipped `friction` study is
# μ = 0, 1e-4, 0.1, 1 at N = 500 (about an hour on 2 cores); `LMPFLOW_NOTEBOOK_SMALL=1` runs
# the seconds-long `tiny` sweep (μ = 0.1 and 1, two window rates) instead.

# %%
import os
from pathlib import Path

import pandas as pd
from IPython.display import Image, Markdown, display

import lmpflow
from lmpflow.figures.chapter import draw, write_table

SMALL = os.environ.get("LMPFLOW_NOTEBOOK_SMALL") == "1"
NAME = "tiny" if SMALL else "friction"
analyses = lmpflow.study(NAME, out=f"runs/notebook-{NAME}", progress=False)
print(len(analyses), "branches")

# %%
out = Path(f"runs/notebook-{NAME}/report")
out.mkdir(parents=True, exist_ok=True)
paths = write_table(analyses, out)
table = pd.read_csv(out / "table12_2.csv")
table

# %%
display(Markdown((out / "table12_2.md").read_text()))

# %%
fig = draw("fig12_1", analyses, out / "fig12_1.png")
Image(filename=str(fig))
