from pastex.scenes import case_files_markdown

print(case_files_markdown(), end="")
