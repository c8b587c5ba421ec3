"""``bivla reproduce``: the paper's training plan as data, the manifest, training one
configuration, the results page and the resumable stages."""
