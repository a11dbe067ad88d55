/**
 * The home page: a New scene form (a prompt with seed, quality and backend, or the user's own 2:1 panorama)
 * with the job's live progress (stage, bar, elapsed time, cancel), and the list of scenes.
 */
import { api, followJob, ServerError, type Backends, type Interpretation, type Job, type KindCount, type SceneSummary } from './api';

const PRESETS: Record<string, number> = { draft: 512, standard: 2048, high: 4096 };

/** What an uploaded panorama must be when the server does not say (the same as the server's defaults). */
export const DEFAULT_UPLOAD: Backends['upload'] = {
  formats: ['image/png', 'image/jpeg'],
  aspect: 2,
  aspect_tolerance: 0.02,
  min_width: 256,
  max_width: 8192,
  max_bytes: 64 * 1024 * 1024,
};

/** Stage ids the server reports, in words. */
const STAGES: Record<string, string> = {
  starting: 'starting',
  import: 'reading your panorama',
  panorama: 'painting the panorama',
  write: 'saving the panorama',
  depth: 'estimating depth',
  segment: 'finding objects',
  layers: 'splitting into layers',
  align: 'aligning layers',
  lift: 'turning layers into Gaussians',
  objects: 'cutting out objects',
  fit: 'fitting the Gaussians',
  capture: 'matching the panorama',
  bundle: 'writing the scene',
  complete: 'finishing',
  done: 'finishing',
};

export function stageLabel(stage: string): string {
  return STAGES[stage] ?? stage.replace(/[_-]+/g, ' ');
}

/** m:ss (or h:mm:ss) of whole seconds. */
export function formatElapsed(seconds: number): string {
  const s = Math.max(0, Math.floor(seconds));
  const mm = String(Math.floor(s / 60) % 60);
  const ss = String(s % 60).padStart(2, '0');
  return s >= 3600 ? `${Math.floor(s / 3600)}:${mm.padStart(2, '0')}:${ss}` : `${mm}:${ss}`;
}

/** The image format from the file's first bytes (what the server checks too), or null. */
export function sniffImage(head: Uint8Array): 'image/png' | 'image/jpeg' | null {
  const png = [0x89, 0x50, 0x4e, 0x47, 0x0d, 0x0a, 0x1a, 0x0a];
  if (head.length >= 8 && png.every((b, i) => head[i] === b)) return 'image/png';
  if (head.length >= 3 && head[0] === 0xff && head[1] === 0xd8 && head[2] === 0xff) return 'image/jpeg';
  return null;
}

function mib(bytes: number): string {
  return `${(bytes / 2 ** 20).toFixed(bytes < 10 * 2 ** 20 ? 1 : 0)} MiB`;
}

/**
 * Why an image cannot be uploaded as a panorama, in words that say what to change; null when it can.
 * `width`/`height` are null when the browser could not decode it.
 */
export function panoramaProblem(
  file: { name: string; bytes: number; format: string | null; width: number | null; height: number | null },
  limits: Backends['upload'] = DEFAULT_UPLOAD,
): string | null {
  const name = `“${file.name}”`;
  if (file.format === null || !limits.formats.includes(file.format))
    return `${name} is not a PNG or JPEG image. Save the panorama as .png or .jpg and choose it again.`;
  if (file.bytes > limits.max_bytes)
    return `${name} is ${mib(file.bytes)}; the server takes at most ${mib(limits.max_bytes)}. Save it as JPEG or at a smaller size and choose it again.`;
  if (file.width === null || file.height === null || file.width < 1 || file.height < 1)
    return `${name} could not be read as an image (the file may be damaged). Export it again as PNG or JPEG.`;
  const { width, height } = file;
  // within the tolerance of 2:1 the server resamples it (e.g. 1181 × 591 from some exporters) and says so
  const tolerance = limits.aspect_tolerance ?? 0;
  if (Math.abs(width / height / limits.aspect - 1) > tolerance + 1e-9) {
    const fix = width % 2 === 0 ? ` (this one would be ${width} × ${width / 2})` : '';
    return `${name} is ${width} × ${height} px, but an equirectangular 360° panorama is exactly twice as wide as it is tall (2:1, e.g. 4096 × 2048). Choose a full 360° panorama, or crop or resize this one to 2:1${fix}.`;
  }
  const made = limits.aspect * height; // the width once resampled to 2:1 (the server keeps the height)
  if (made < limits.min_width)
    return `${name} is only ${width} × ${height} px; a panorama needs to be at least ${limits.min_width} × ${limits.min_width / 2}. Choose a larger one.`;
  if (made > limits.max_width)
    return `${name} is ${width} × ${height} px; the server takes at most ${limits.max_width} × ${limits.max_width / 2}. Resize it to that and choose it again.`;
  return null;
}

/** What to change after a job failed, from the server's error message. */
export function failureAdvice(error: string | null, kind: Job['kind']): string {
  const message = (error ?? '').trim();
  const limit = /time limit of (\d+) s exceeded/.exec(message);
  if (limit) return `It took longer than the server allows (${limit[1]} s). Choose the draft quality${kind === 'import' ? ' or upload a smaller panorama' : ''} and create it again.`;
  if (/worker process exited/.test(message)) return 'The generator stopped unexpectedly (often it ran out of memory). Choose a lower quality or a smaller panorama and try again.';
  if (/server stopped/.test(message)) return 'The server restarted while this scene was being made. Create it again.';
  if (kind === 'import') return 'Check that the image is a full 360° equirectangular panorama (2:1), or try a smaller one.';
  return 'Try again; if it fails again, change the description or the seed, or choose the draft quality.';
}

/** A request refused before a job started, in words. */
export function requestProblem(err: unknown, upload: boolean): string {
  if (!(err instanceof ServerError))
    return `The server could not be reached (${(err as Error).message}). Check that it is running (make run), then try again.`;
  if (err.status === 503) return 'The server is busy with other scenes; try again in a minute.';
  if (err.status === 413) return `${err.message}. Save the panorama as JPEG or at a smaller size and choose it again.`;
  if (err.status === 415) return `${err.message}. Save it as .png or .jpg and choose it again.`;
  if (err.field === 'image') return `${err.message}. Choose a 2:1 equirectangular PNG or JPEG.`;
  const fields: Record<string, string> = { prompt: 'description', seed: 'seed', width: 'quality', backend: 'generator' };
  const what = err.field ? fields[err.field] ?? err.field : null;
  return what ? `${err.message}; change the ${what} and try again.` : `${err.message}${upload ? ' (upload)' : ''}`;
}

const words = (kind: string) => kind.replace(/_/g, ' ');
const IRREGULAR: Record<string, string> = { cactus: 'cacti', shelf: 'shelves', snowman: 'snowmen' };
/** "2 chairs", "3 cacti", "1 coffee table". */
export function plural(count: number, kind: string): string {
  const name = words(kind);
  if (count === 1) return `1 ${name}`;
  const last = name.split(' ').pop()!;
  const many = IRREGULAR[last] ?? (/(s|x|ch|sh)$/.test(last) ? `${last}es` : /[^aeiou]y$/.test(last) ? `${last.slice(0, -1)}ies` : `${last}s`);
  return `${count} ${name.slice(0, name.length - last.length)}${many}`;
}
const counted = (items: KindCount[]) => items.map((c) => plural(c.count, c.kind)).join(', ');

/** What the generator understood, one line per fact, in the order a person checks them. */
export function describeInterpretation(i: Interpretation): { label: string; text: string }[] {
  const lines = [{ label: 'Scene', text: `${words(i.scene_type)} (${i.indoor ? 'indoors' : 'outdoors'}; from ${i.scene_from})` }];
  lines.push({ label: 'Objects', text: i.objects.length ? counted(i.objects) : i.empty ? 'none (an empty place)' : 'none named' });
  if (i.added.length) lines.push({ label: 'Added', text: `${counted(i.added)}${i.added_why ? ` (${i.added_why})` : ''}` });
  else if (i.empty) lines.push({ label: 'Added', text: 'nothing: the prompt says empty' });
  const missing = i.objects.filter((o) => (i.built.find((b) => b.kind === o.kind)?.count ?? 0) < o.count);
  if (missing.length) lines.push({ label: 'No room for', text: missing.map((o) => words(o.kind)).join(', ') });
  // the WordNet chain where it says more than the word and its target ("veranda → terrace (veranda → porch)")
  const chain = (m: Interpretation['mapped'][number]) =>
    m.source === 'wordnet' && m.via.some((v) => v !== m.word && v !== m.to) ? ` (${m.via.join(' → ')})` : '';
  const mapped = i.mapped.map((m) => `${m.word} → ${m.to}${chain(m)}`);
  if (mapped.length) lines.push({ label: 'Read as', text: mapped.join('; ') });
  if (i.excluded.length) lines.push({ label: 'Left out', text: i.excluded.map(words).join(', ') });
  const cannot = i.not_buildable.filter((n) => !n.negated);
  if (cannot.length) lines.push({ label: 'Cannot build', text: cannot.map((n) => `${n.words} (${n.what})`).join('; ') });
  if (i.ignored.length) lines.push({ label: 'Ignored', text: i.ignored.join(', ') });
  if (i.nonsense) lines.push({ label: 'Note', text: 'no word was understood: the default scene is built' });
  return lines;
}

interface Chosen {
  file: File;
  check: Promise<string | null>;
}

export function mountHome(root: HTMLElement): void {
  root.innerHTML = `
    <section id="new-scene">
      <h2>New scene</h2>
      <form id="create" novalidate>
        <label for="prompt">Describe a place</label>
        <input id="prompt" name="prompt" type="text" maxlength="2000" placeholder="a cozy living room with a sofa and a lamp" />
        <dl id="interpretation" class="interpretation" role="status" aria-live="polite" hidden></dl>
        <fieldset id="generate-options">
          <legend class="sr-only">Generation settings</legend>
          <label for="seed">Seed</label> <input id="seed" name="seed" type="number" min="0" max="4294967295" value="0" />
          <label for="quality">Quality</label>
          <select id="quality" name="quality">
            <option value="draft">draft (512 px)</option>
            <option value="standard" selected>standard (2048 px)</option>
            <option value="high">high (4096 px)</option>
          </select>
          <label for="backend">Generator</label>
          <select id="backend" name="backend" data-state="loading"><option value="">loading…</option></select>
        </fieldset>
        <div class="upload">
          <label for="panorama">or start from your own 360° panorama</label>
          <input id="panorama" name="panorama" type="file" accept="image/png,image/jpeg,.png,.jpg,.jpeg" />
          <button id="panorama-clear" type="button" class="secondary" hidden>Remove</button>
          <p id="upload-check" class="hint" role="status">A 2:1 equirectangular PNG or JPEG. The description above, if any, becomes its caption.</p>
        </div>
        <button id="create-submit" type="submit">Create</button>
      </form>
      <div id="job" hidden>
        <p class="job-line"><span id="job-stage"></span> <span id="job-elapsed" data-seconds="0"></span></p>
        <progress id="job-progress" max="1" value="0"></progress>
        <button id="job-cancel" type="button">Cancel</button>
      </div>
      <p id="create-error" role="alert" hidden></p>
    </section>
    <section>
      <h2>Scenes</h2>
      <ul id="scenes" class="scenes"></ul>
    </section>`;
  const form = root.querySelector<HTMLFormElement>('#create')!;
  const fileInput = root.querySelector<HTMLInputElement>('#panorama')!;
  const clear = root.querySelector<HTMLButtonElement>('#panorama-clear')!;
  const state: { limits: Backends['upload']; chosen: Chosen | null } = { limits: DEFAULT_UPLOAD, chosen: null };
  const backends = loadBackends(root).then((b) => {
    if (b) state.limits = b.upload;
    return b;
  });

  fileInput.addEventListener('change', () => {
    const file = fileInput.files?.[0];
    state.chosen = file ? { file, check: backends.then(() => checkFile(file, state.limits)) } : null;
    void showChoice(root, state.chosen);
  });
  clear.addEventListener('click', () => {
    fileInput.value = '';
    state.chosen = null;
    void showChoice(root, null);
  });
  let pending: ReturnType<typeof setTimeout> | undefined;
  const reread = () => {
    clearTimeout(pending);
    pending = setTimeout(() => void showInterpretation(root, state.chosen !== null), 300);
  };
  root.querySelector('#prompt')!.addEventListener('input', reread);
  root.querySelector('#seed')!.addEventListener('input', reread);
  root.querySelector('#backend')!.addEventListener('change', reread);
  fileInput.addEventListener('change', reread);
  clear.addEventListener('click', reread);
  form.addEventListener('submit', (event) => {
    event.preventDefault();
    void create(root, form, state.chosen);
  });
  void refresh(root);
}

let asked = 0;

/** Ask the server what the offline generator reads in the prompt and show it (a later answer wins). */
async function showInterpretation(root: HTMLElement, uploading: boolean): Promise<void> {
  const box = root.querySelector<HTMLElement>('#interpretation')!;
  const prompt = root.querySelector<HTMLInputElement>('#prompt')!.value.trim();
  const backend = root.querySelector<HTMLSelectElement>('#backend')!.value;
  const seed = Number(root.querySelector<HTMLInputElement>('#seed')!.value) || 0;
  const ticket = ++asked;
  if (!prompt || uploading || (backend && backend !== 'procedural')) {
    box.hidden = true; // an upload is not generated; a learned backend reads the prompt its own way
    return;
  }
  try {
    const { interpretation } = await api.interpret(prompt, Math.max(0, Math.floor(seed)));
    if (ticket !== asked) return;
    box.replaceChildren(
      ...describeInterpretation(interpretation).flatMap(({ label, text }) => [
        Object.assign(document.createElement('dt'), { textContent: label }),
        Object.assign(document.createElement('dd'), { textContent: text }),
      ]),
    );
    box.dataset.scene = interpretation.scene_type;
    box.hidden = false;
  } catch {
    if (ticket === asked) box.hidden = true; // the server cannot say: the form works as before
  }
}

async function loadBackends(root: HTMLElement): Promise<Backends | null> {
  const select = root.querySelector<HTMLSelectElement>('#backend')!;
  try {
    const backends = await api.backends();
    select.replaceChildren(
      ...backends.panorama.map((b) =>
        Object.assign(document.createElement('option'), { value: b.id, textContent: b.offline ? b.label : `${b.label} (needs network)`, selected: b.id === backends.default }),
      ),
    );
    // one choice: shown for what it is, but not a choice to make (its value is still sent)
    select.disabled = backends.panorama.length < 2;
    select.title = select.disabled ? 'the only generator this server has' : '';
    select.dataset.state = 'ready';
    return backends;
  } catch {
    select.replaceChildren(Object.assign(document.createElement('option'), { value: '', textContent: 'server default' }));
    select.disabled = true;
    select.dataset.state = 'unavailable';
    return null;
  }
}

async function checkFile(file: File, limits: Backends['upload']): Promise<string | null> {
  const format = sniffImage(new Uint8Array(await file.slice(0, 16).arrayBuffer()));
  let width: number | null = null;
  let height: number | null = null;
  if (format !== null && file.size <= limits.max_bytes) {
    const url = URL.createObjectURL(file);
    try {
      const img = new Image();
      img.src = url;
      await img.decode();
      [width, height] = [img.naturalWidth, img.naturalHeight];
    } catch {
      // not decodable: reported below
    } finally {
      URL.revokeObjectURL(url);
    }
  }
  return panoramaProblem({ name: file.name, bytes: file.size, format, width, height }, limits);
}

async function showChoice(root: HTMLElement, chosen: Chosen | null): Promise<void> {
  const note = root.querySelector<HTMLElement>('#upload-check')!;
  const options = root.querySelector<HTMLFieldSetElement>('#generate-options')!;
  const clear = root.querySelector<HTMLButtonElement>('#panorama-clear')!;
  root.querySelector<HTMLElement>('#create-error')!.hidden = true;
  options.disabled = chosen !== null; // seed, quality and generator do not apply to an uploaded panorama
  clear.hidden = chosen === null;
  if (!chosen) {
    note.dataset.state = '';
    note.textContent = 'A 2:1 equirectangular PNG or JPEG. The description above, if any, becomes its caption.';
    return;
  }
  note.dataset.state = 'checking';
  note.textContent = `Checking “${chosen.file.name}”…`;
  const problem = await chosen.check;
  if (root.querySelector<HTMLInputElement>('#panorama')!.files?.[0] !== chosen.file) return; // another file was chosen meanwhile
  note.dataset.state = problem ? 'bad' : 'ok';
  note.textContent = problem ?? `“${chosen.file.name}” is a 2:1 panorama (${mib(chosen.file.size)}). Create builds the 3D scene from it.`;
}

async function create(root: HTMLElement, form: HTMLFormElement, chosen: Chosen | null): Promise<void> {
  const errorBox = root.querySelector<HTMLElement>('#create-error')!;
  const submit = root.querySelector<HTMLButtonElement>('#create-submit')!;
  if (submit.disabled) return;
  errorBox.hidden = true;
  const data = new FormData(form);
  const prompt = String(data.get('prompt') ?? '').trim();
  submit.disabled = true;
  try {
    let ids: { job_id: string; scene_id: string };
    if (chosen) {
      const problem = await chosen.check;
      if (problem) return showError(errorBox, `Not uploaded: ${problem}`);
      ids = await api.uploadPanorama(chosen.file, chosen.file.name, prompt);
    } else {
      const backend = root.querySelector<HTMLSelectElement>('#backend')!.value;
      ids = await api.createScene(prompt, Number(data.get('seed') ?? 0), PRESETS[String(data.get('quality'))] ?? PRESETS.standard!, backend || undefined);
    }
    void refresh(root);
    await watch(root, ids, chosen ? 'import' : 'generate');
  } catch (err) {
    showError(errorBox, requestProblem(err, chosen !== null));
  } finally {
    submit.disabled = false;
  }
}

async function watch(root: HTMLElement, ids: { job_id: string; scene_id: string }, kind: Job['kind']): Promise<void> {
  const errorBox = root.querySelector<HTMLElement>('#create-error')!;
  const panel = root.querySelector<HTMLElement>('#job')!;
  const stage = root.querySelector<HTMLElement>('#job-stage')!;
  const elapsed = root.querySelector<HTMLElement>('#job-elapsed')!;
  const bar = root.querySelector<HTMLProgressElement>('#job-progress')!;
  const cancel = root.querySelector<HTMLButtonElement>('#job-cancel')!;
  const started = performance.now();
  const tick = () => {
    const seconds = Math.floor((performance.now() - started) / 1000);
    elapsed.dataset.seconds = String(seconds);
    elapsed.textContent = formatElapsed(seconds);
  };
  tick();
  const timer = setInterval(tick, 1000);
  bar.value = 0;
  stage.textContent = kind === 'import' ? 'uploaded · queued' : 'queued';
  panel.hidden = false;
  cancel.disabled = false;
  cancel.onclick = () => {
    cancel.disabled = true;
    api.cancel(ids.job_id).catch((err: unknown) => {
      cancel.disabled = false;
      const why = err instanceof ServerError && err.status === 401 ? 'this server needs an edit token to cancel jobs' : (err as Error).message;
      showError(errorBox, `Could not cancel: ${why}.`);
    });
  };
  try {
    const job = await followJob(ids.job_id, (update) => {
      if (update.status === 'queued' || update.status === 'running')
        stage.textContent = `${update.status}${update.stage ? ` · ${stageLabel(update.stage)}` : ''}`;
      bar.value = update.progress;
    });
    if (job.status === 'done') {
      stage.textContent = 'done · opening the scene';
      location.assign(`/scenes/${ids.scene_id}`);
      return;
    }
    panel.hidden = true;
    showError(
      errorBox,
      job.status === 'cancelled'
        ? `Cancelled after ${formatElapsed((performance.now() - started) / 1000)}. Change the settings and create it again when you like.`
        : `The scene could not be made: ${job.error ?? 'the server gave no reason'}. ${failureAdvice(job.error, job.kind ?? kind)}`,
    );
    void refresh(root);
  } catch (err) {
    panel.hidden = true;
    showError(errorBox, `${(err as Error).message}. Reload the page to see whether the scene was finished.`);
  } finally {
    clearInterval(timer);
  }
}

function showError(box: HTMLElement, text: string): void {
  box.textContent = text;
  box.hidden = false;
}

async function refresh(root: HTMLElement): Promise<void> {
  const list = root.querySelector<HTMLUListElement>('#scenes')!;
  try {
    const { scenes } = await api.scenes();
    list.replaceChildren(...scenes.map(sceneCard));
    if (scenes.length === 0) list.replaceChildren(Object.assign(document.createElement('li'), { className: 'empty', textContent: 'No scenes yet: describe a place above, or upload a panorama.' }));
  } catch (err) {
    list.replaceChildren(Object.assign(document.createElement('li'), { className: 'empty', textContent: `Scenes unavailable: ${(err as Error).message}` }));
  }
}

function sceneCard(scene: SceneSummary): HTMLLIElement {
  const li = document.createElement('li');
  li.dataset.status = scene.status;
  li.dataset.scene = scene.scene_id;
  const link = Object.assign(document.createElement('a'), { href: `/scenes/${scene.scene_id}` });
  const uploaded = scene.settings?.['backend'] === 'upload';
  const title = scene.prompt || (uploaded ? '(uploaded panorama)' : '(no prompt)');
  if (scene.panorama) link.append(Object.assign(document.createElement('img'), { src: scene.panorama, alt: `panorama of ${title}`, loading: 'lazy' }));
  else link.append(Object.assign(document.createElement('div'), { className: 'thumb', textContent: scene.status === 'pending' ? 'being made…' : scene.status === 'failed' ? 'failed' : 'no panorama' }));
  const caption = Object.assign(document.createElement('span'), { className: 'title', textContent: title });
  const meta = Object.assign(document.createElement('span'), { className: 'meta' });
  const when = new Date(scene.created_at * 1000);
  const time = Object.assign(document.createElement('time'), { dateTime: when.toISOString(), textContent: when.toLocaleString() });
  const facts = [`rev ${scene.revision}`];
  if (uploaded) facts.push('uploaded');
  if (scene.status !== 'ready') facts.push(scene.status);
  meta.append(time, ` · ${facts.join(' · ')}`);
  link.append(caption, meta);
  li.append(link);
  return li;
}
