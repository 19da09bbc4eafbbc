"""What the renderers share: :mod:`~reports.common.bundle` (reading bundles), :mod:`~reports.common.pdf` (the PDF
builder), :mod:`~reports.common.style` (one colour and name per controller, one line style per surface),
:mod:`~reports.common.figures` (fitted time axes, legends, captions), :mod:`~reports.common.text` (numbers, units,
abbreviations) and :mod:`~reports.common.readability` (the rules of a report's text)."""
