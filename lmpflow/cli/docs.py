"""``lmpflow claims``: the chapter's claims as one table (Markdown and CSV for the docs), from
the committed study CSVs."""

from __future__ import annotations

from pathlib import Path

import click

from lmpflow.cli.common import fail


@click.command("claims")
@click.option("--data", "data_dir", type=click.Path(path_type=Path), default=Path("benchmarks"),
              show_default=True, help="folder of the committed study CSVs (convergence/, "
              "viscosity/, multirate/, ratedrop/, kt/)")
@click.option("--out", "md_out", type=click.Path(path_type=Path), default=None,
              metavar="FILE.md", help="also write the table as Markdown (e.g. docs/claims.md)")
@click.option("--csv", "csv_out", type=click.Path(path_type=Path), default=None,
              metavar="FILE.csv", help="also write the table as CSV (e.g. docs/claims.csv)")
def claims_cmd(data_dir: Path, md_out: Path | None, csv_out: Path | None) -> None:
    """The chapter's claims, one row each: the quantity measured, its value, the events or
    runs behind it, rates, N, CPU time and a verdict (holds / contradicted / not resolved,
    with the reason), from the study CSVs under --data (lmpflow/post/claims/)."""
    from lmpflow.bench.convergence import FIT_MAX_RATE, SLOW_SETTING
    from lmpflow.post import claims as cl

    try:
        rows, cpu = cl.report(data_dir, cl.LadderProtocol(FIT_MAX_RATE, SLOW_SETTING))
    except FileNotFoundError as err:
        fail(str(err))
    command = "lmpflow claims" + (f" --data {data_dir}" if data_dir != Path("benchmarks")
                                  else "")
    command += (f" --out {md_out}" if md_out else "") + (f" --csv {csv_out}" if csv_out else "")
    text = cl.markdown(rows, cpu, command)
    click.echo(text)
    for path, write in ((md_out, lambda p: p.write_text(text + "\n")),
                        (csv_out, lambda p: cl.table(rows).to_csv(p, index=False))):
        if path is not None:
            path.parent.mkdir(parents=True, exist_ok=True)
            write(path)
            click.echo(f"wrote {path}", err=True)
