//! Figures (plotters, generic over the drawing backend, PNG and SVG), the HTML index and the
//! JSON summaries. The report layer only reads result types.
