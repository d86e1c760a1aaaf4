"""Monte-Carlo campaigns: seeded trials, Dask execution, interruption-safe storage, replay."""

from pegtube.campaign.runner import find_trial, load_spec, replay, run_campaign, same_result
from pegtube.campaign.spec import CampaignSpec, TrialSpec, make_trials
from pegtube.campaign.store import ResultStore
from pegtube.campaign.trial import COLUMNS, run_trial

__all__ = [
    "COLUMNS",
    "CampaignSpec",
    "ResultStore",
    "TrialSpec",
    "find_trial",
    "load_spec",
    "make_trials",
    "replay",
    "run_campaign",
    "run_trial",
    "same_result",
]
