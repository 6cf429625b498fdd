// Typeset the formulas that pymdownx.arithmatex (generic mode, mkdocs.yml) leaves in the pages
// as \( ... \) in span.arithmatex and \[ ... \] in div.arithmatex, with the KaTeX copy in
// javascripts/katex/ (no network needed when the pages are read).
document.addEventListener("DOMContentLoaded", function () {
  document.querySelectorAll(".arithmatex").forEach(function (el) {
    var tex = el.textContent.trim();
    var display = el.tagName === "DIV";
    if (tex.startsWith("\\(") || tex.startsWith("\\[")) tex = tex.slice(2, -2);
    katex.render(tex, el, { displayMode: display, throwOnError: false });
  });
});
