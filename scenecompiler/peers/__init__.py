"""Other renderers judged against the float64 reference (docs/peers.md): ``validate --image`` (:mod:`.judge`)
and ``peer cycles`` (:mod:`.cycles`, :mod:`.blender_job`, the UsdLux conformance suite :mod:`.suite` and its
table :mod:`.table`)."""
