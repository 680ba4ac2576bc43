"""``impedance-gym eval``'s report: the pipeline (:mod:`.pipeline`) and its output directory (:mod:`.output`), the
content (:mod:`.content`), the passivity-guard section (:mod:`.guard`), the plots (:mod:`.plots`) and the
Markdown/HTML rendering (:mod:`.render`)."""
