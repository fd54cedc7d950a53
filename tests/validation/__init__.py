

def out_dir(tmp_path, name):
    """``$PASTEX_VALIDATION_OUT/<name>`` (created), or ``tmp_path/<name>`` without it."""
    import os
    from pathlib import Path

    root = os.environ.get("PASTEX_VALIDATION_OUT")
    d = Path(root) / name if root else tmp_path / name
    d.mkdir(parents=True, exist_ok=True)
    return d
