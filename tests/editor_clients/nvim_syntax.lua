-- Driven by tests/test_editor_clients.py: for each file listed (one a line) in $STLC_FILES,
-- open it with editors/vim on the runtimepath and record the filetype, and each line's
-- syntax group at every byte (`synID`, the innermost group; "" where none), in $STLC_REPORT.
local report = {}
for _, path in ipairs(vim.fn.readfile(os.getenv("STLC_FILES"))) do
  vim.cmd.edit(vim.fn.fnameescape(path))
  local lines = {}
  for lnum = 1, vim.fn.line("$") do
    local groups = {}
    for col = 1, #vim.fn.getline(lnum) do
      groups[col] = vim.fn.synIDattr(vim.fn.synID(lnum, col, 1), "name")
    end
    lines[lnum] = groups
  end
  report[path] = { filetype = vim.bo.filetype, lines = lines }
  vim.cmd("bwipeout!")
end
vim.fn.writefile({ vim.json.encode(report) }, os.getenv("STLC_REPORT"))
vim.cmd("qa!")
