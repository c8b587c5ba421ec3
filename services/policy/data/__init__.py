"""What training reads: DABI samples of recorded datasets, the sample contract and its sampler,
and a synthetic DABI-shaped dataset."""
