"""ETH/UCY: five leave-one-out splits of the BIWI and UCY recordings, metres, 0.4 s."""

from __future__ import annotations

from ssagcn.config import CONFIG_DIR, SPLITS, ConfigError, load_config
from ssagcn.data.datasets.base import Dataset, register_dataset, with_data
from ssagcn.resources import BASELINE_DIR


@register_dataset("eth_ucy")
class EthUcy(Dataset):
    """ETH/UCY, five leave-one-out splits (``--split``), metres, 0.4 s (:mod:`ssagcn.data.windows`)."""

    name = "eth_ucy"
    units, time_step = "m", 0.4
    has_splits = True
    disjoint_phases = True  # the leave-one-out splits as published
    #: the val-chosen best family (docs/experiments.md, "The best model as the default"), then the
    #: paper-faithful model
    default_models = {"ssagcn_goal": "{split}_goal", "ssagcn": "{split}"}
    paper_model = "{split}"
    cv_noise_file = BASELINE_DIR / "eth_ucy_cv_noise.json"
    default_split = "zara1"

    @staticmethod
    def phase_files(data_cfg, phase):
        from ssagcn.data.windows import split_files

        return split_files(data_cfg.root, data_cfg.split, phase)

    def train_config(self, config, layers, sets, split=None):
        if config:
            return load_config(config, list(sets), split=split, layers=list(layers))
        return load_config(CONFIG_DIR / f"{split or self.default_split}.yaml", list(sets), layers=list(layers))

    def splits_of(self, splits):
        unknown = sorted(set(splits or ()) - set(SPLITS))
        if unknown:
            raise ConfigError(f"--split {','.join(unknown)}: not an ETH/UCY split ({', '.join(SPLITS)})")
        return list(splits or SPLITS)

    def model_config(self, cfg, split=None):
        """The model's own data settings; on another ``split``, that split's shipped ones."""
        self.check_model(cfg)
        if split is None or split == cfg.data.split:
            return cfg
        return with_data(cfg, self.split_config(split).data)
