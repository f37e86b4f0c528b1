title: Stochastic Optimal Control and Reinforcement Learning
author: The course team
copyright: "2026"
logo: ""
only_build_toc_files: true
exclude_patterns: [_build, .venv, "**/.ipynb_checkpoints", README.md, chapters/README.md, benchmarks]

execute:
  execute_notebooks: cache
  cache: _build/.jupyter_cache
  timeout: 60
  allow_errors: false
  stderr_output: remove-warn

parse:
  myst_enable_extensions:
    - amsmath
    - dollarmath
    - colon_fence
    - deflist
    - linkify
    - substitution

bibtex_bibfiles:
  - references.bib

# The public repository of the book: the one place its address is set. The Binder and Colab
# buttons open the notebooks from there, on the branch below, and each notebook's first cell
# installs the package from there on Colab (`make colab` rewrites that cell from these two lines;
# tests/test_launch.py checks that they agree). Placeholder until the book has a public home:
# replace your-org/socrl-book with the real owner/name, then run `make colab`.
repository:
  url: https://github.com/your-org/socrl-book
  path_to_book: ""
  branch: main

html:
  use_repository_button: false
  use_issues_button: false
  home_page_in_navbar: false

# Launch buttons on every notebook page (Binder reads binder/requirements.txt and binder/runtime.txt).
# The download button (.ipynb and .md source, print to PDF) is the theme's default, on every page.
# A class's own JupyterHub gets a button too: set jupyterhub_url (README: "Running the notebooks
# on a JupyterHub"); the button opens the notebook through nbgitpuller.
launch_buttons:
  notebook_interface: jupyterlab
  binderhub_url: https://mybinder.org
  colab_url: https://colab.research.google.com
  # jupyterhub_url: https://hub.example.edu

latex:
  latex_documents:
    targetname: book.tex

sphinx:
  extra_extensions:
    - sphinx.ext.autodoc
    - sphinx.ext.autosummary
    - sphinx.ext.napoleon
    - sphinx_proof
    - sphinx_exercise
  local_extensions:
    book_html: _ext
    mathjax_local: _ext
    editions: _ext
    lib_api: _ext
  config:
    # MathJax 4 served from the book itself (installed by make, copied into _static by
    # _ext/mathjax_local.py, which also turns on its line breaking of wide displays).
    mathjax_path: mathjax/tex-chtml.js
    nitpicky: true
    # A print can reach the page as several stream outputs; show each stream as one block.
    nb_merge_streams: true
    numfig: true
    math_numfig: true
    math_eqref_format: "({number})"
    bibtex_reference_style: author_year
    bibtex_default_style: plain
    proof_minimal_theme: false
    suppress_warnings: ["mystnb.unknown_mime_type"]
    # The API pages (api/): numpydoc docstrings read by napoleon, members in source order.
    # Parameter and return types stay text ("array_like, shape (S, A)"), not references.
    autodoc_member_order: bysource
    autodoc_typehints: signature
    autodoc_preserve_defaults: true
    autosummary_generate: false
    napoleon_google_docstring: false
    napoleon_numpy_docstring: true
    napoleon_use_param: false
    napoleon_use_rtype: false
    napoleon_use_ivar: true

