

def test_a_cluster_gives_the_same_trace_as_this_process_over_generations():
    # Each generation scatters the campaign again: a repeated scatter of equal data must not
    # lose the previous generation's key (it did with hashed keys: "lost dependencies").
    from anfitsmc_ros.campaign.runner import dask_client
    space, train, start = tune.load_space(), tiny(TRAIN), load_gains()
    local = tune.tune_law(LAW, space, train, start, popsize=2, generations=2, seed=5)
    with dask_client(1) as client:
        remote = tune.tune_law(LAW, space, train, start, popsize=2, generations=2, seed=5,
                               client=client)
    assert remote.trace == local.trace
