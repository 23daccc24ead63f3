"""Pictures, animations and the WebGL replay page.

``mhpsim.viz.show(recording_or_rollout)`` displays the replay inline in Jupyter
(:func:`mhpsim.viz.viewer.show`); ``viz.pictures`` draws paper-style pictures and GIFs.
"""


def show(what, trial=None, height=600, robot=None):
    """Replay a recording file, a recording dict or a :class:`mhpsim.Rollout` inline in a
    notebook (an iframe holding the self-contained page; no server).  See
    :func:`mhpsim.viz.viewer.show`."""
    from mhpsim.viz.viewer import show as _show
    return _show(what, trial=trial, height=height, robot=robot)
