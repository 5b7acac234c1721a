"""The network: the social soft attention graph (graph), scene encoders and attention, SSAGCN."""
