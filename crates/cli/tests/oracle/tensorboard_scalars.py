"""Reads a run's TensorBoard folder with the `tensorboard` package (as `tensorboard --logdir`
does) and prints every scalar as JSON: {tag: [[step, value], ...]}. NaN prints as null."""
import json
import math
import sys

from tensorboard.backend.event_processing import event_accumulator

acc = event_accumulator.EventAccumulator(
    sys.argv[1], size_guidance={event_accumulator.SCALARS: 0}
)
acc.Reload()
out = {
    tag: [[e.step, None if math.isnan(e.value) else e.value] for e in acc.Scalars(tag)]
    for tag in acc.Tags()["scalars"]
}
print(json.dumps(out))
