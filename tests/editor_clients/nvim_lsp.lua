-- Driven by tests/test_editor_clients.py: Neovim as the language server's client. The init
-- file is a Neovim snippet of docs/editing.md, which configures `stlc lsp`; this opens the
-- spec named by $STLC_SPEC and writes what it saw to $STLC_REPORT (JSON): the diagnostics,
-- the answer to every request the server advertises, a quick fix applied, a rename applied
-- ($STLC_STEPS, when set, names the steps to take). Each step is recorded as
-- {ok = true, value = ...} or {ok = false, error = "..."}, so one failing step does not hide
-- the others.

local T = tonumber(os.getenv("STLC_TIMEOUT_MS")) or 30000
local report = {}

local only = os.getenv("STLC_STEPS")

local function step(name, fn)
  if only and not vim.tbl_contains(vim.split(only, ","), name) then return end
  local ok, value = pcall(fn)
  report[name] = ok and { ok = true, value = value } or { ok = false, error = tostring(value) }
end

local function finish()
  vim.fn.writefile({ vim.json.encode(report) }, os.getenv("STLC_REPORT"))
  vim.cmd("qa!")
end

vim.cmd.edit(vim.fn.fnameescape(os.getenv("STLC_SPEC")))
local bufnr = vim.api.nvim_get_current_buf()
report.filetype = vim.bo[bufnr].filetype
report.commentstring = vim.bo[bufnr].commentstring

local client
local started = vim.wait(T, function()
  client = vim.lsp.get_clients({ bufnr = bufnr, name = "stlc" })[1]
  return client ~= nil and client.initialized == true
end, 50)
if not started then
  report.attach = { ok = false, error = "the server did not attach within " .. T .. " ms" }
  finish()
  return
end
report.attach = { ok = true, value = client.offset_encoding }

local function text()
  return table.concat(vim.api.nvim_buf_get_lines(bufnr, 0, -1, false), "\n")
end

local function diagnostics()
  local found = {}
  for _, d in ipairs(vim.diagnostic.get(bufnr)) do
    found[#found + 1] = { code = d.code, lnum = d.lnum, col = d.col, end_lnum = d.end_lnum,
                          end_col = d.end_col, message = d.message, severity = d.severity }
  end
  table.sort(found, function(a, b) return a.lnum < b.lnum or (a.lnum == b.lnum and a.col < b.col) end)
  return found
end

local function request(method, params)
  local answer, err = client:request_sync(method, params, T, bufnr)
  if answer == nil then error(method .. ": no answer (" .. tostring(err) .. ")", 0) end
  if answer.err then
    error(method .. ": error " .. tostring(answer.err.code) .. ": " .. tostring(answer.err.message), 0)
  end
  return answer.result
end

-- (0-based line, UTF-16 column) of the first `word` on a line containing `context`
local function position(word, context)
  for i, line in ipairs(vim.api.nvim_buf_get_lines(bufnr, 0, -1, false)) do
    if line:find(context or word, 1, true) then
      local col = line:find(word, 1, true)
      if col then return { line = i - 1, character = col - 1 } end
    end
  end
  error("no `" .. word .. "` in the buffer")
end

local uri = vim.uri_from_bufnr(bufnr)
local doc = { uri = uri }

step("diagnostics", function()
  if not vim.wait(T, function() return #vim.diagnostic.get(bufnr) > 0 end, 50) then
    error("no diagnostics within " .. T .. " ms")
  end
  return diagnostics()
end)

-- every request the server says it answers, with params that make sense for this file
step("capabilities", function()
  local caps = client.server_capabilities or {}
  local at = { textDocument = doc, position = position(os.getenv("STLC_HOVER_WORD")) }
  local whole = { start = { line = 0, character = 0 },
                  ["end"] = { line = vim.api.nvim_buf_line_count(bufnr), character = 0 } }
  local requests = {
    hoverProvider = { "textDocument/hover", at },
    definitionProvider = { "textDocument/definition", at },
    completionProvider = { "textDocument/completion", at },
    documentFormattingProvider = { "textDocument/formatting",
      { textDocument = doc, options = { tabSize = 4, insertSpaces = true } } },
    documentSymbolProvider = { "textDocument/documentSymbol", { textDocument = doc } },
    referencesProvider = { "textDocument/references",
      vim.tbl_extend("force", at, { context = { includeDeclaration = true } }) },
    documentHighlightProvider = { "textDocument/documentHighlight", at },
    signatureHelpProvider = { "textDocument/signatureHelp", at },
    foldingRangeProvider = { "textDocument/foldingRange", { textDocument = doc } },
    inlayHintProvider = { "textDocument/inlayHint", { textDocument = doc, range = whole } },
    workspaceSymbolProvider = { "workspace/symbol", { query = "" } },
    semanticTokensProvider = { "textDocument/semanticTokens/full", { textDocument = doc } },
    diagnosticProvider = { "textDocument/diagnostic", { textDocument = doc } },
  }
  local answers = {}
  for capability, req in pairs(requests) do
    if caps[capability] then
      local ok, result = pcall(request, req[1], req[2])
      answers[capability] = ok and { ok = true, empty = result == nil or result == vim.NIL }
                               or { ok = false, error = tostring(result) }
    end
  end
  return answers
end)

-- where the server colours (semantic tokens), Neovim highlights the keyword with them
step("semantic_highlight", function()
  if not client.server_capabilities.semanticTokensProvider then return vim.NIL end
  local at = position(os.getenv("STLC_KEYWORD"))
  local tokens = {}
  vim.wait(T, function()
    tokens = vim.inspect_pos(bufnr, at.line, at.character).semantic_tokens
    return #tokens > 0
  end, 50)
  local types = {}
  for _, token in ipairs(tokens) do types[#types + 1] = token.opts.hl_group end
  return types
end)

step("quickfix", function()
  local first = vim.diagnostic.get(bufnr)[1]
  local raw = first.user_data and first.user_data.lsp
  if not raw then error("the diagnostic carries no LSP original") end
  local actions = request("textDocument/codeAction", {
    textDocument = doc, range = raw.range,
    context = { diagnostics = { raw }, only = { "quickfix" } },
  }) or {}
  local titles, chosen = {}, nil
  for _, action in ipairs(actions) do
    titles[#titles + 1] = action.title
    if chosen == nil and action.title:find(os.getenv("STLC_FIX_WORD"), 1, true) then
      chosen = action
    end
  end
  if chosen == nil then error("no quick fix naming the replacement among " .. vim.inspect(titles)) end
  if chosen.edit == nil and chosen.data ~= nil then
    chosen = request("codeAction/resolve", chosen)
  end
  if chosen.edit == nil then error("the quick fix has no edit: " .. vim.inspect(chosen)) end
  vim.lsp.util.apply_workspace_edit(chosen.edit, client.offset_encoding)
  local clean = vim.wait(T, function() return #vim.diagnostic.get(bufnr) == 0 end, 50)
  return { titles = titles, text = text(), clean = clean, diagnostics = diagnostics() }
end)

step("rename", function()
  local at = { textDocument = doc, position = position(os.getenv("STLC_RENAME_FROM"),
                                                       os.getenv("STLC_RENAME_CONTEXT")) }
  local refused = nil
  local provider = client.server_capabilities.renameProvider
  if type(provider) == "table" and provider.prepareProvider then
    local keyword = { textDocument = doc, position = position(os.getenv("STLC_KEYWORD")) }
    local ok, result = pcall(request, "textDocument/prepareRename", keyword)
    refused = (not ok) or result == nil or result == vim.NIL
  end
  local edit = request("textDocument/rename",
    vim.tbl_extend("force", at, { newName = os.getenv("STLC_RENAME_TO") }))
  if edit == nil or edit == vim.NIL then error("textDocument/rename answered null") end
  vim.lsp.util.apply_workspace_edit(edit, client.offset_encoding)
  return { text = text(), keyword_refused = refused }
end)

finish()
