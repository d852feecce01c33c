"""my_pd: a controller plugin of quad_smc_nn (docs/plugins.md)."""
