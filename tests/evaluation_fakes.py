"""Small stand-ins shared by the evaluation tests."""


class DictGroundTruth:
    """A ground-truth source over ``{object_id: (grasps, success)}`` (the interface of
    :class:`gpnet.evaluate.inputs.DatasetGroundTruth`)."""

    def __init__(self, sets):
        self.sets = sets

    def object_ids(self):
        return list(self.sets)

    def grasps(self, object_id):
        return self.sets[object_id]
