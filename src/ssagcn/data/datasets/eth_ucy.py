"""ETH/UCY: five leave-one-out splits of the BIWI and UCY recordings, metres, 0.4 s."""

from __future__ import annotations

from ssagcn.config import CONFIG_DIR, SPLITS, ConfigError, load_config
from ssagcn.data.datasets.base import Dataset, _evaluated, register_dataset


@register_dataset("eth_ucy")
class EthUcy(Dataset):
    """ETH/UCY, five leave-one-out splits (``--split``), metres, 0.4 s (:mod:`ssagcn.data`)."""

    name = "eth_ucy"
    has_splits = True

    @staticmethod
    def phase_files(data_cfg, phase):
        from ssagcn.data.windows import split_files

        return split_files(data_cfg.root, data_cfg.split, phase)

    def train_config(self, config, layers, sets, split=None):
        if config:
            return load_config(config, list(sets), split=split, layers=list(layers))
        return load_config(CONFIG_DIR / f"{split or 'zara1'}.yaml", list(sets), layers=list(layers))

    def splits_of(self, splits):
        return list(splits or SPLITS)

    def evaluate(self, models, splits, phase, seeds, samples, sampler):
        splits = self.splits_of(splits)
        for ref in (models or {}).values():
            if len(splits) != 1 and "{split}" not in ref:
                raise ConfigError(f"{ref}: with several --split values, a model must contain '{{split}}' "
                                  "(e.g. --pretrained '{split}_purposive' or --checkpoint 'runs/{split}/model.pt')")
        return _evaluated(models or {"ssagcn": "{split}"}, splits, seeds, phase, samples, sampler)

    def select_cv_noise(self, splits):
        from ssagcn.evaluation.benchmark import select_cv_noise
        from ssagcn.data.windows import load_split
        from ssagcn.progress import progress

        out = {}
        for split in progress(self.splits_of(splits), "select-cv-noise"):
            cfg = load_config(CONFIG_DIR / f"{split}.yaml")
            out[split] = select_cv_noise(load_split(cfg.data, "val"), cfg.data.obs_len, cfg.data.pred_len)
        return out
