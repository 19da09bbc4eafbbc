"""Report building: figures and PDF documents from study results (generated output goes to reports/out/)."""
