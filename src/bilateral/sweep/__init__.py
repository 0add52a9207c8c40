"""bilateral.sweep: Monte-Carlo and parameter-sweep campaigns of the SSP on dask.distributed.

::

    from bilateral.sweep import load_campaign, run_campaign, summarize

    campaign = load_campaign("ssp/campaigns/plant-uncertainty.toml")
    report = run_campaign(campaign, "results/plant-uncertainty.parquet", workers=2)
    print(format_summary(summarize(campaign, rows(campaign, report.records)), campaign))

See docs/sweep.md (campaign format, resume, reproducibility) and
``bilateral sweep --help``.
"""

from bilateral.cosim.lazy import exports

_EXPORTS = {
    "campaign": ("Campaign", "CampaignError", "Variable", "load_campaign", "parse_campaign"),
    "runner": ("RunReport", "journal_path", "read_journal", "read_table", "rows", "run_campaign", "write_table"),
    "summary": ("format_summary", "plot_summary", "summarize", "write_summary"),
    "worker": ("metrics_of", "run_sample"),
}
_WHERE = {name: module for module, names in _EXPORTS.items() for name in names}

__all__ = [
    "Campaign", "CampaignError", "Variable", "load_campaign", "parse_campaign", "RunReport",
    "run_campaign", "rows", "write_table", "read_table", "journal_path", "read_journal",
    "summarize", "format_summary", "plot_summary", "write_summary", "metrics_of", "run_sample",
]


__getattr__, __dir__ = exports(__name__, globals(), _WHERE)
