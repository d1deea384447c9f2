"""fleet.gcs: the operator's ground station (docs/gcs.md): :mod:`.observer` (the fleet's
picture), :mod:`.alerts`, :mod:`.feed` (the picture as a stream, for the live map),
:mod:`.command` (commands with answers), :mod:`.record`, :mod:`.replay`, :mod:`.plot`,
:mod:`.bridge` (Foxglove), :mod:`.channels` and :mod:`.mcapio` (the recording's format)."""
